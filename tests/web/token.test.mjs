// The viewer against a server started with API tokens (--auth-token-file): the token dialog, a
// wrong token refused with the server's reason, the right one kept for the tab and sent with
// every request (meshes and event streams included), a scene uploaded and planned with its
// progress streamed, a cancelled dialog, a read token's write refused with a visible 403, the
// header's token button replacing and forgetting the token; and, without a token file, no
// dialog at all.

import assert from 'node:assert/strict';
import {execFileSync} from 'node:child_process';
import {mkdtempSync, rmSync} from 'node:fs';
import {tmpdir} from 'node:os';
import {join} from 'node:path';
import {after, before, describe, test} from 'node:test';

import {apiJson, BINARY, launchBrowser, openPage, pageState, screenshot, SOURCE_DIR, startServer, storeExample}
  from './harness.mjs';

const WAIT = {timeout: 90000};
const TOKEN = /dsm_[A-Za-z0-9_-]{43}/;
const WRONG = `dsm_${'A'.repeat(43)}`;

const CUBE_OBJ = 'v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nv 0 0 0.1\nv 0.1 0 0.1\nv 0 0.1 0.1\n' +
    'v 0.1 0.1 0.1\nf 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\n' +
    'f 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n';

/** The server with tokens from `tokenFile`, and the admin token it printed (when it made the file). */
async function startWithTokens(tokenFile, {expectToken = true} = {}) {
  const server = await startServer(['--auth-token-file', tokenFile]);
  // Printed before the address; stderr and stdout are read apart, so give it a moment.
  for (let i = 0; expectToken && i < 100 && !TOKEN.test(server.stderr()); i++) {
    await new Promise((r) => setTimeout(r, 100));
  }
  const printed = server.stderr().match(TOKEN);
  return {server, printed: printed ? printed[0] : null};
}

/** A scene of one uploaded mesh (drawn from GET /v1/meshes/{id}/data); returns its id. */
async function storeMeshScene(base, token) {
  const upload = await fetch(`${base}/v1/meshes?format=obj`, {
    method: 'POST', body: CUBE_OBJ, headers: {'Content-Type': 'model/obj', Authorization: `Bearer ${token}`}});
  assert.equal(upload.status, 201);
  const mesh = (await upload.json()).id;
  const r = await apiJson(base, 'POST', '/v1/scenes', {
    version: 1, name: 'an uploaded cube',
    bodies: [{id: 1, name: 'cube', shape: {type: 'mesh', mesh, scale: 1}, density: 500, pose: {position: [0, 0, 0]}}],
  }, {token});
  assert.equal(r.status, 201, JSON.stringify(r.data));
  return r.data.id;
}

const dialogOpen = (page) => page.evaluate(() => document.querySelector('#token-dialog').open);
const storedToken = (page) => page.evaluate(() => sessionStorage.getItem('dismantle.token'));

/** Waits for the token dialog, types `token` and presses OK. */
async function enterToken(page, token) {
  await page.waitForSelector('#token-dialog[open]', WAIT);
  await page.fill('#token-input', token);
  await page.click('#token-ok');
}

/**
 * Records the Authorization header of every API request the page makes (/v1/...), in the order
 * they were sent. Returns a function that resolves with that list once the headers of all requests so far are read.
 */
function recordAuth(page) {
  const seen = [];
  const pending = [];
  page.on('request', (r) => {
    const url = new URL(r.url());
    if (!url.pathname.startsWith('/v1/')) return;
    const entry = {path: url.pathname, method: r.method()};
    seen.push(entry);
    pending.push(r.allHeaders().then((h) => (entry.authorization = h.authorization || null)));
  });
  return async () => {
    await Promise.all(pending);
    return seen;
  };
}

describe('viewer with API tokens', () => {
  let dir, tokenFile, server, admin, browser;
  const scenes = {};
  const pages = [];

  before(async () => {
    dir = mkdtempSync(join(tmpdir(), 'dismantle-tokens-'));
    tokenFile = join(dir, 'tokens.txt');
    ({server, printed: admin} = await startWithTokens(tokenFile));
    assert.match(admin || '', TOKEN, `no token on stderr: ${server.stderr()}`);
    assert.equal(admin.length, 47);
    // Nothing without the token: the API says how to authenticate.
    const refused = await fetch(`${server.url}/v1/scenes`);
    assert.equal(refused.status, 401);
    assert.match(refused.headers.get('WWW-Authenticate'), /^Bearer realm="dismantle"/);
    scenes.mesh = await storeMeshScene(server.url, admin);
    scenes.tower = await storeExample(server.url, 'tower.json', {token: admin});  // the newest: shown first
    browser = await launchBrowser();
  });

  after(async () => {
    for (const p of pages) await p.close().catch(() => {});
    if (browser) await browser.close();
    if (server) await server.stop();
    if (dir) rmSync(dir, {recursive: true, force: true});
  });

  /** A page in a new context (its own sessionStorage), with the expected 401 and 403 answers not counted. */
  async function open() {
    const {page, problems} = await openPage(browser, `${server.url}/`);
    pages.push(page);
    const noProblems = () => assert.deepEqual(
        problems.splice(0).filter((p) => !/status of 40[13] \((Unauthorized|Forbidden)\)/.test(p)), []);
    return {page, noProblems};
  }

  let main;  // the page of the first tests, with the admin token

  test('asks for the token, refuses a wrong one with the server\'s reason, then loads the scenes', async () => {
    main = await open();
    const {page} = main;
    const requests = recordAuth(page);
    await page.waitForSelector('#token-dialog[open]', WAIT);
    assert.match(await page.textContent('#token-dialog'),
                 /This server needs an API token \(ask its operator, or see the token printed when it first started\)/);
    assert.equal(await page.getAttribute('#token-input', 'type'), 'password');
    assert.equal(await page.isVisible('#token-error'), false);
    assert.equal(await page.locator('#scene-select option').count(), 0);
    await screenshot(page, 'token-01-dialog');

    await page.fill('#token-input', WRONG);
    await page.click('#token-ok');
    await page.waitForSelector('#token-error:not([hidden])', WAIT);
    assert.match(await page.textContent('#token-error'), /refused: the token is not one of this server's/);
    assert.equal(await dialogOpen(page), true);
    assert.equal(await page.inputValue('#token-input'), '');
    assert.equal(await storedToken(page), null);  // a refused token is not kept
    await screenshot(page, 'token-02-wrong');

    await page.fill('#token-input', admin);
    await page.click('#token-ok');
    await page.waitForFunction(() => window.dismantle.state.viewerReady && window.dismantle.state.plansReady,
                               null, WAIT);
    assert.equal(await dialogOpen(page), false);
    const state = await pageState(page);
    assert.equal(state.sceneId, scenes.tower);
    assert.equal(await page.locator('#scene-select option').count(), 2);
    assert.equal(await storedToken(page), admin);
    assert.equal(await page.isVisible('#token-button'), true);
    assert.equal(await page.textContent('#token-button'), 'Token ✓');
    assert.equal(await page.evaluate(() => window.dismantle.auth.prompts), 2);  // asked, then asked again
    // The scene's contacts come in a request of their own, with the token too.
    await page.waitForFunction(() => window.dismantle.state.contacts !== null, null, WAIT);
    assert.equal(await page.isVisible('#errors'), false);

    // A mesh is drawn from GET /v1/meshes/{id}/data, which needs the token as well.
    await page.selectOption('#scene-select', scenes.mesh);
    await page.waitForFunction((id) => window.dismantle.state.sceneId === id && window.dismantle.state.viewerReady,
                               scenes.mesh, WAIT);
    const vertices = await page.evaluate(() => {
      let n = 0;
      window.dismantle.view3d.bodies.get(1).group.traverse((o) => o.isMesh && (n += o.geometry.getAttribute('position').count));
      return n;
    });
    assert.equal(vertices, 36);
    const seen = await requests();
    const meshData = seen.filter((r) => r.path.endsWith('/data'));
    assert.equal(meshData.length, 1);
    assert.equal(meshData[0].authorization, `Bearer ${admin}`);
    // The first request went without a token (it may have left before `seen` listened), its
    // second try with the wrong one, and every request after the dialog with the right one.
    const wrong = seen.findIndex((r) => r.authorization === `Bearer ${WRONG}`);
    assert.ok(wrong >= 0 && wrong <= 1, JSON.stringify(seen.slice(0, 3)));
    assert.deepEqual(seen.slice(0, wrong).map((r) => r.authorization), wrong ? [null] : []);
    assert.deepEqual(seen.slice(wrong + 1).filter((r) => r.authorization !== `Bearer ${admin}`), []);
    main.noProblems();
  });

  test('uploads a scene and runs a plan with its progress streamed with the token', async () => {
    const {page} = main;
    const requests = recordAuth(page);
    await page.setInputFiles('#upload', join(SOURCE_DIR, 'examples/experiment2.json'));
    await page.waitForFunction(() => window.dismantle.state.viewerReady && window.dismantle.state.plansReady &&
                               /^Table I experiment 2/.test(window.dismantle.state.scene.name), null, WAIT);
    const sceneId = (await pageState(page)).sceneId;
    assert.notEqual(sceneId, scenes.tower);
    assert.notEqual(sceneId, scenes.mesh);
    const stored = await apiJson(server.url, 'GET', `/v1/scenes/${sceneId}`, undefined, {token: admin});
    assert.equal(stored.status, 200);

    await page.click('#plan-start');
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, WAIT);
    const state = await pageState(page);
    assert.ok(state.progressEvents >= 1, 'at least one progress event reached the page');
    assert.equal(await page.getAttribute('#plan-progress', 'value'), '1');
    const graph = (await apiJson(server.url, 'GET', `/v1/graphs/${state.graphId}`, undefined, {token: admin})).data;
    assert.equal(state.graphShown, graph.nodes);
    assert.equal(await page.textContent('#counters [data-counter="stable_configurations"]'),
                 String(graph.summary.stable_configurations));
    // The plan's events came over one stream that carried the token.
    const seen = await requests();
    const streams = seen.filter((r) => r.path.endsWith('/events'));
    assert.equal(streams.length, 1);
    assert.equal(streams[0].authorization, `Bearer ${admin}`);
    assert.ok(seen.some((r) => r.method === 'POST' && r.path === '/v1/scenes'));
    assert.deepEqual(seen.filter((r) => r.authorization !== `Bearer ${admin}`), []);
    assert.equal(await page.evaluate(() => window.dismantle.auth.prompts), 2);  // not asked again
    await screenshot(page, 'token-03-plan');
    main.noProblems();
  });

  test('a cancelled dialog leaves the scenes unloaded with a clear error; the token button enters it later', async () => {
    const {page, noProblems} = await open();
    await page.waitForSelector('#token-dialog[open]', WAIT);
    await page.click('#token-cancel');
    await page.waitForSelector('#errors:not([hidden])', WAIT);
    assert.equal(await dialogOpen(page), false);
    assert.equal(await page.textContent('#errors-title'), 'Scenes: API token needed (401)');
    assert.match(await page.textContent('#errors-detail'), /needs an API token and none was given/);
    assert.equal(await page.locator('#scene-select option').count(), 0);
    assert.equal(await page.textContent('#token-button'), 'Token needed');
    await screenshot(page, 'token-04-cancelled');

    await page.click('#errors-close');
    await page.click('#token-button');
    await enterToken(page, admin);
    await page.waitForFunction(() => window.dismantle.state.viewerReady, null, WAIT);
    assert.equal(await page.locator('#scene-select option').count(), 3);
    assert.equal(await page.textContent('#token-button'), 'Token ✓');
    noProblems();
  });

  test('a read token shows the scenes, and a write with it gets a visible 403, not the dialog', async () => {
    const reader = execFileSync(BINARY, ['token', 'create', '--file', tokenFile, '--name', 'reader', '--scope', 'read'],
                                {encoding: 'utf8'}).trim();
    assert.match(reader, TOKEN);
    // Tokens are read when the server starts: start it again on the same file (the admin token
    // stays; the database is a new one).
    await server.stop();
    server = null;
    const restarted = await startWithTokens(tokenFile, {expectToken: false});
    server = restarted.server;
    assert.equal(restarted.printed, null, 'no new token printed for an existing file');
    const towerId = await storeExample(server.url, 'tower.json', {token: admin});
    const denied = await apiJson(server.url, 'POST', '/v1/scenes', '{}', {token: reader});
    assert.equal(denied.status, 403);
    assert.equal(denied.data.type, 'urn:dismantle:problem:forbidden');

    const {page, noProblems} = await open();
    await enterToken(page, reader);
    await page.waitForFunction((id) => window.dismantle.state.sceneId === id && window.dismantle.state.plansReady,
                               towerId, WAIT);
    const jobsBefore = (await apiJson(server.url, 'GET', `/v1/jobs?scene=${towerId}`, undefined, {token: admin}))
        .data.items.length;
    await page.click('#plan-start');
    await page.waitForSelector('#errors:not([hidden])', WAIT);
    assert.match(await page.textContent('#errors-title'), /^Plan: .* \(403\)$/);
    assert.match(await page.textContent('#errors-detail'), /read scope/);
    assert.equal(await dialogOpen(page), false);
    assert.equal(await page.evaluate(() => window.dismantle.auth.prompts), 1);
    assert.equal(await page.isEnabled('#plan-start'), true);
    assert.equal((await apiJson(server.url, 'GET', `/v1/jobs?scene=${towerId}`, undefined, {token: admin}))
        .data.items.length, jobsBefore);
    // An upload is refused the same way.
    await page.setInputFiles('#upload', join(SOURCE_DIR, 'examples/overhang.json'));
    await page.waitForFunction(() => /Upload of overhang\.json: /.test(
        document.querySelector('#errors-title').textContent), null, WAIT);
    assert.equal(await page.textContent('#errors-title'), 'Upload of overhang.json: Forbidden (403)');
    assert.match(await page.textContent('#errors-detail'), /read scope/);
    await screenshot(page, 'token-05-read-scope');
    await page.click('#errors-close');

    // The token button replaces the read token with the write one: the plan runs.
    await page.click('#token-button');
    await page.waitForSelector('#token-dialog[open]', WAIT);
    assert.equal(await page.isVisible('#token-forget'), true);
    await page.fill('#token-input', admin);
    await page.click('#token-ok');
    assert.equal(await storedToken(page), admin);
    await page.click('#plan-start');
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, WAIT);
    assert.equal(await page.isVisible('#errors'), false);

    // Forgotten, the next request asks again.
    await page.click('#token-button');
    await page.click('#token-forget');
    assert.equal(await storedToken(page), null);
    assert.equal(await page.textContent('#token-button'), 'Token needed');
    const prompts = await page.evaluate(() => window.dismantle.auth.prompts);
    await page.selectOption('#plan-goal', 'removable');
    await page.click('#plan-start');
    await enterToken(page, admin);
    await page.waitForFunction((n) => window.dismantle.auth.prompts === n + 1 &&
                               window.dismantle.state.goalReady && window.dismantle.state.planState === 'succeeded',
                               prompts, WAIT);
    noProblems();
  });
});

describe('viewer without API tokens', () => {
  let server, browser;

  before(async () => {
    server = await startServer();
    await storeExample(server.url, 'tower.json');
    browser = await launchBrowser();
  });

  after(async () => {
    if (browser) await browser.close();
    if (server) await server.stop();
  });

  test('never shows the token dialog or button', async () => {
    const {page, problems} = await openPage(browser, `${server.url}/`);
    await page.waitForFunction(() => window.dismantle && window.dismantle.state.viewerReady &&
                               window.dismantle.state.plansReady, null, WAIT);
    await page.click('#plan-start');
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, WAIT);
    assert.equal(await page.evaluate(() => window.dismantle.auth.prompts), 0);
    assert.equal(await dialogOpen(page), false);
    assert.equal(await page.isVisible('#token-button'), false);
    assert.equal(await storedToken(page), null);
    assert.deepEqual(problems, []);
  });
});
