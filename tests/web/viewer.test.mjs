// The viewer in Debian's Chromium against the real server: load a scene, pick a body, reject a
// bad upload by field, run a plan with live progress, browse the graph, step a sequence, ask an
// extract query, play a motion plan, cancel a long plan, show a graph of thousands of nodes
// without freezing the page, and ask the plan goals (removable, sequence with motions, free) with
// their answers in text and in 3D. Every test ends with no console or page errors.

import assert from 'node:assert/strict';
import {createHash} from 'node:crypto';
import {readFileSync} from 'node:fs';
import {join} from 'node:path';
import {after, before, describe, test} from 'node:test';

import {apiJson, launchBrowser, openPage, pageState, screenshot, SOURCE_DIR, startServer, storeExample}
  from './harness.mjs';

const WAIT = {timeout: 90000};

/** The ASAP beam's five OBJ parts (real CAD data, ../shared/data) and a scene naming them by file. */
const BEAM_DIR = join(SOURCE_DIR, '../shared/data/asap_beam_assembly');
const BEAM_PARTS = ['0.obj', '1.obj', '2.obj', '3.obj', '6.obj'];
const BEAM_SCENE = join(SOURCE_DIR, 'examples/asap_beam.json');

const CUBE_OBJ = 'v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nv 0 0 0.1\nv 0.1 0 0.1\nv 0 0.1 0.1\n' +
    'v 0.1 0.1 0.1\nf 1 3 4\nf 1 4 2\nf 5 6 8\nf 5 8 7\nf 1 2 6\nf 1 6 5\nf 3 7 8\nf 3 8 4\n' +
    'f 1 5 7\nf 1 7 3\nf 2 4 8\nf 2 8 6\n';

/** A scene with one body of every shape type, its mesh uploaded first; returns its id. */
async function storeShapes(base) {
  const upload = await fetch(`${base}/v1/meshes?format=obj`, {method: 'POST', body: CUBE_OBJ,
                                                               headers: {'Content-Type': 'model/obj'}});
  assert.equal(upload.status, 201);
  const mesh = (await upload.json()).id;
  const at = (x, z) => ({position: [x, 0, z]});
  const scene = {
    version: 1, name: 'every shape',
    bodies: [
      {id: 1, name: 'box', shape: {type: 'box', size: [0.1, 0.1, 0.1]}, density: 500, pose: at(0, 0.05)},
      {id: 2, name: 'ball', shape: {type: 'sphere', radius: 0.05}, density: 500, pose: at(0.3, 0.05)},
      {id: 3, name: 'can', shape: {type: 'cylinder', radius: 0.04, length: 0.12}, density: 500, pose: at(0.6, 0.06)},
      {id: 4, name: 'ell', density: 500, pose: at(0.9, 0.02), shape: {type: 'compound', parts: [
        {shape: {type: 'box', size: [0.12, 0.04, 0.04]}, pose: {position: [0, 0, 0]}},
        {shape: {type: 'box', size: [0.04, 0.04, 0.08]}, pose: {position: [0.04, 0, 0.06]}}]}},
      {id: 5, name: 'uploaded cube', shape: {type: 'mesh', mesh, scale: 1}, density: 500, pose: at(1.2, 0)},
      {id: 6, name: 'inline cube', density: 500, pose: at(1.5, 0), shape: {type: 'mesh',
        vertices: [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.1, 0.1, 0], [0, 0, 0.1], [0.1, 0, 0.1], [0, 0.1, 0.1], [0.1, 0.1, 0.1]],
        triangles: [[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4], [2, 6, 7], [2, 7, 3],
                    [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]]}},
    ],
  };
  const r = await apiJson(base, 'POST', '/v1/scenes', scene);
  assert.equal(r.status, 201, JSON.stringify(r.data));
  return r.data.id;
}

/**
 * Shows the tower with its plans listed, then asks a plan of `goal` from the form, all
 * optimizations on. Returns the id of the goal plan shown before, for goalAnswered.
 */
async function startGoal(page, towerId, goal, {motions = false, target} = {}) {
  if ((await pageState(page)).sceneId !== towerId) {
    await page.selectOption('#scene-select', towerId);
  }
  await page.waitForFunction((id) => window.dismantle.state.sceneId === id && window.dismantle.state.plansReady,
                             towerId, WAIT);
  for (const o of ['A', 'B', 'C', 'D']) await page.check(`#optimizations input[value="${o}"]`);
  await page.selectOption('#plan-goal', goal);
  if (motions) await page.check('#plan-motions');
  else if (await page.isEnabled('#plan-motions')) await page.uncheck('#plan-motions');
  if (target !== undefined) await page.fill('#plan-target', String(target));
  const previous = await shownGoal(page);
  await page.click('#plan-start');
  return previous;
}

/** The id of the goal plan on screen, or null. */
function shownGoal(page) {
  return page.evaluate(() => (window.dismantle.state.goal ? window.dismantle.state.goal.jobId : null));
}

/**
 * Waits for the goal plan started from the page to be answered (another one than `previous`, the
 * plan shown when it was started); returns the job as the server has it.
 */
async function goalAnswered(page, base, previous) {
  await page.waitForFunction((before) => {
    const st = window.dismantle.state;
    return st.goalReady && st.goal.jobId !== before && st.planState === 'succeeded';
  }, previous, WAIT);
  const jobId = await page.evaluate(() => window.dismantle.state.goal.jobId);
  return (await apiJson(base, 'GET', `/v1/jobs/${jobId}`)).data;
}

/** Every body's colour in 3D (hex) and its mark, by id. */
function bodyColors(page) {
  return page.evaluate(() => {
    const out = {};
    for (const [id, entry] of window.dismantle.view3d.bodies) {
      out[id] = {drawn: entry.material.color.getHex(), own: entry.color, mark: entry.mark};
    }
    return out;
  });
}

/** Moves the time slider as a user would (an input event). */
function scrub(page, value) {
  return page.evaluate((v) => {
    const slider = document.querySelector('#motion-scrub');
    slider.value = String(v);
    slider.dispatchEvent(new Event('input', {bubbles: true}));
  }, value);
}

describe('viewer', () => {
  let server, browser, page, problems;
  const scenes = {};

  before(async () => {
    server = await startServer();
    // Stored in this order, so the tower is the newest and the page's default.
    scenes.shapes = await storeShapes(server.url);
    scenes.stacks = await storeExample(server.url, 'six_stacks.json');
    scenes.experiment2 = await storeExample(server.url, 'experiment2.json');
    scenes.tower = await storeExample(server.url, 'tower.json');
    browser = await launchBrowser();
    ({page, problems} = await openPage(browser, `${server.url}/`));
    await page.waitForFunction(() => window.dismantle && window.dismantle.state.viewerReady, null, WAIT);
  });

  after(async () => {
    if (browser) await browser.close();
    if (server) await server.stop();
  });

  const noProblems = () => assert.deepEqual(problems.splice(0), []);

  test('shows the newest scene in WebGL and picks a body with its mass and contacts', async () => {
    const state = await pageState(page);
    assert.equal(state.sceneId, scenes.tower);
    const gl = await page.evaluate(() => window.dismantle.view3d.glRenderer());
    assert.match(gl, /\S/);
    assert.ok(await page.evaluate(() => window.dismantle.view3d.renderCount) > 0);
    assert.equal(await page.locator('#scene-select option').count(), 4);
    assert.match(await page.textContent('#scene-meta'), /4 bodies \(4 movable\)/);

    // Contacts arrive separately; wait for them, then click the middle block where it is drawn.
    await page.waitForFunction(() => window.dismantle.state.contacts !== null, null, WAIT);
    const at = await page.evaluate(() => window.dismantle.view3d.screenPoint(2));
    await page.mouse.click(at.x, at.y);
    await page.waitForFunction(() => window.dismantle.state.selectedBody === 2, null, WAIT);
    const scene = (await apiJson(server.url, 'GET', `/v1/scenes/${scenes.tower}`)).data;
    const middle = scene.bodies.find((b) => b.id === 2);
    assert.equal(await page.textContent('#body-id'), '2');
    assert.equal(await page.textContent('#body-name'), middle.name);
    assert.equal(await page.textContent('#body-mass'), `${middle.mass_properties.mass.toPrecision(3)} kg`);
    const contacts = await page.textContent('#body-contacts');
    assert.match(contacts, /1 \(bottom block\)/);
    assert.match(contacts, /3 \(top block\)/);
    assert.doesNotMatch(contacts, /ground|can/);
    // Clicking empty sky clears the selection.
    const box = await page.locator('#view3d canvas').boundingBox();
    await page.mouse.click(box.x + 10, box.y + 10);
    await page.waitForFunction(() => window.dismantle.state.selectedBody === null, null, WAIT);
    await screenshot(page, '01-scene');
    noProblems();
  });

  test('draws every shape type, an uploaded mesh included, where the scene puts it', async () => {
    await page.selectOption('#scene-select', scenes.shapes);
    await page.waitForFunction((id) => window.dismantle.state.sceneId === id && window.dismantle.state.viewerReady,
                               scenes.shapes, WAIT);
    const drawn = await page.evaluate(() => {
      const out = {};
      for (const [id, entry] of window.dismantle.view3d.bodies) {
        let meshes = 0, vertices = 0;
        entry.group.traverse((o) => {
          if (o.isMesh) meshes++, (vertices += o.geometry.getAttribute('position').count);
        });
        out[id] = {meshes, vertices, position: entry.group.position.toArray()};
      }
      return out;
    });
    assert.deepEqual(Object.keys(drawn).sort(), ['1', '2', '3', '4', '5', '6']);
    assert.equal(drawn[4].meshes, 2);                      // the compound's two parts
    assert.equal(drawn[5].vertices, 36);                   // 12 triangles, flat shaded
    assert.equal(drawn[6].vertices, 36);
    assert.deepEqual(drawn[5].position, [1.2, 0, 0]);
    // The uploaded mesh is picked where it is drawn.
    const at = await page.evaluate(() => window.dismantle.view3d.screenPoint(5));
    await page.mouse.click(at.x, at.y);
    await page.waitForFunction(() => window.dismantle.state.selectedBody === 5, null, WAIT);
    assert.equal(await page.textContent('#body-shape'), 'mesh');
    await screenshot(page, '01-shapes');
    noProblems();
  });

  test('a bad upload lists the invalid fields by pointer and stores nothing', async () => {
    const before = (await apiJson(server.url, 'GET', '/v1/scenes')).data.items.length;
    const bad = JSON.stringify({
      version: 1, name: 'bad',
      bodies: [{id: 1, shape: {type: 'box', size: [0.1, -0.1, 0.1]}, density: 500,
                pose: {position: [0, 0, 0.05]}}],
    });
    await page.setInputFiles('#upload', {name: 'bad.json', mimeType: 'application/json', buffer: Buffer.from(bad)});
    await page.waitForSelector('#errors:not([hidden])', WAIT);
    assert.match(await page.textContent('#errors-title'), /Upload of bad\.json.*422/);
    assert.match(await page.textContent('#errors-list'), /\/bodies\/0\/shape\/size/);
    await page.setInputFiles('#upload', {name: 'broken.json', mimeType: 'application/json', buffer: Buffer.from('{"bodies": [')});
    await page.waitForFunction(() => /broken\.json.*400/.test(document.querySelector('#errors-title').textContent), null, WAIT);
    await screenshot(page, '02-bad-upload');
    assert.equal((await apiJson(server.url, 'GET', '/v1/scenes')).data.items.length, before);
    await page.click('#errors-close');
    // Both 4xx answers were logged by Chromium as failed resources; they were provoked here.
    problems.splice(0);
  });

  test('runs a plan with live progress, then shows its counters and graph', async () => {
    await page.selectOption('#scene-select', scenes.experiment2);
    await page.waitForFunction((id) => window.dismantle.state.sceneId === id && window.dismantle.state.viewerReady,
                               scenes.experiment2, WAIT);
    await page.click('#plan-start');
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, WAIT);
    const state = await pageState(page);
    assert.ok(state.progressEvents >= 1, 'at least one progress event reached the page');
    assert.equal(await page.getAttribute('#plan-progress', 'value'), '1');

    const graph = (await apiJson(server.url, 'GET', `/v1/graphs/${state.graphId}`)).data;
    const counter = (k) => page.textContent(`#counters [data-counter="${k}"]`);
    assert.equal(await counter('stable_configurations'), String(graph.summary.stable_configurations));
    assert.equal(await counter('sequences'), graph.summary.sequences);
    assert.equal(await counter('attempts'), String(graph.summary.attempts));
    assert.equal(await counter('decided_by_A'), String(graph.summary.decided_by_A));
    assert.equal(state.graphShown, graph.nodes);
    const drawn = await page.evaluate(() => window.dismantle.graphView.counts());
    assert.equal(drawn.nodes, graph.nodes);
    // Every edge is one removal between two stable configurations: at least nodes - 1.
    assert.ok(drawn.edges >= graph.nodes - 1);
    // Nodes are coloured by how they were decided.
    const nodes = (await apiJson(server.url, 'GET', `/v1/graphs/${state.graphId}/nodes?page_size=1000`)).data.items;
    const colours = {simulated: 'rgb(78,121,167)', A: 'rgb(89,161,79)', B: 'rgb(230,180,34)', C: 'rgb(176,122,161)'};
    for (const decided of new Set(nodes.map((n) => n.decided_by))) {
      const mask = nodes.find((n) => n.decided_by === decided).mask;
      const colour = await page.evaluate((m) => window.dismantle.graphView.cy.getElementById(m).style('background-color'), mask);
      assert.equal(colour.replace(/\s/g, ''), colours[decided], `${decided} node ${mask}`);
    }
    noProblems();
  });

  test('clicking a graph node shows that configuration in 3D with the removed bodies ghosted', async () => {
    const graphId = (await pageState(page)).graphId;
    const nodes = (await apiJson(server.url, 'GET', `/v1/graphs/${graphId}/nodes?page_size=1000`)).data.items;
    const target = nodes.find((n) => n.level === 3);
    const at = await page.evaluate((m) => window.dismantle.graphView.screenPoint(m), target.mask);
    await page.mouse.click(at.x, at.y);
    await page.waitForFunction((m) => window.dismantle.state.selectedNode === m, target.mask, WAIT);
    const state = await pageState(page);
    for (const [id, s] of Object.entries(state.bodyStates)) {
      assert.equal(s, target.bodies.includes(Number(id)) ? 'normal' : 'ghost', `body ${id}`);
    }
    assert.equal(await page.textContent('#node-mask'), target.mask);
    assert.match(await page.textContent('#node-text'), new RegExp(`Level 3: ${target.bodies.length} bodies`));
    await screenshot(page, '03-graph-node');
    noProblems();
  });

  test('steps through a sequence and highlights an extract query on the graph', async () => {
    const graphId = (await pageState(page)).graphId;
    const first = (await apiJson(server.url, 'GET', `/v1/graphs/${graphId}/sequences?page_size=1`)).data.items[0];
    await page.click('#sequence-list li:first-child');
    await page.click('#step-forward');
    await page.click('#step-forward');
    let state = await pageState(page);
    assert.deepEqual(state.sequence, first);
    assert.equal(state.step, 2);
    assert.equal(state.bodyStates[first[0]], 'ghost');
    assert.equal(state.bodyStates[first[1]], 'ghost');
    assert.equal(state.bodyStates[first[2]], 'normal');
    await page.click('#step-back');
    state = await pageState(page);
    assert.equal(state.step, 1);
    assert.equal(state.bodyStates[first[1]], 'normal');

    // The sequence, reversed, becomes an assembly demonstration of the scene.
    const demosBefore = (await apiJson(server.url, 'GET', `/v1/scenes/${scenes.experiment2}/demonstrations`)).data.items;
    await page.click('#save-demo');
    await page.waitForFunction(() => /stored/.test(document.querySelector('#demo-text').textContent), null, WAIT);
    const demos = (await apiJson(server.url, 'GET', `/v1/scenes/${scenes.experiment2}/demonstrations`)).data.items;
    assert.equal(demos.length, demosBefore.length + 1);
    assert.deepEqual(demos[demos.length - 1].order, [...first].reverse());

    // Free body 9 (the bottom of a stack): the page shows the server's answer and its path.
    const body = 9;
    const answer = (await apiJson(server.url, 'POST', `/v1/graphs/${graphId}/queries`, {type: 'extract', body})).data;
    await page.selectOption('#extract-body', String(body));
    await page.click('#extract');
    await page.waitForFunction(() => /removing|right away|cannot/.test(document.querySelector('#query-text').textContent), null, WAIT);
    const highlighted = await page.evaluate(() => window.dismantle.graphView.cy.nodes('.path').map((n) => n.id()));
    assert.deepEqual(highlighted.sort(), [...answer.path].sort());
    state = await pageState(page);
    assert.deepEqual(state.sequence, answer.removals);
    for (const id of answer.removals) assert.equal(state.bodyStates[id], 'ghost');
    assert.equal(state.bodyStates[body], 'normal');
    noProblems();
  });

  test('plans removal motions and plays, pauses and scrubs them', async () => {
    await page.click('#sequence-list li:first-child');
    await page.click('#motion-plan');
    await page.waitForFunction(() => window.dismantle.state.motion !== null, null, WAIT);
    const motion = await page.evaluate(() => window.dismantle.state.motion.result);
    const job = (await apiJson(server.url, 'GET', `/v1/jobs/${await page.evaluate(() => window.dismantle.state.motion.jobId)}`)).data;
    assert.deepEqual(motion, job.result);
    assert.equal(await page.locator('#motion-steps li').count(), motion.steps.length);
    assert.equal(await page.locator('#motion-steps li.failed').count(), motion.steps.filter((s) => !s.found).length);

    await page.selectOption('#motion-speed', '4');
    await page.click('#motion-play');
    await page.waitForFunction(() => window.dismantle.state.motionTime > 0.5, null, WAIT);
    await page.click('#motion-play');  // pause
    const paused = (await pageState(page)).motionTime;
    assert.equal((await pageState(page)).motionPlaying, false);
    await page.waitForTimeout(300);
    assert.equal((await pageState(page)).motionTime, paused);
    await screenshot(page, '04-motion');

    // The end of the timeline: every body of the sequence is gone; the start: all are home.
    await scrub(page, 1000);
    let state = await pageState(page);
    for (const step of motion.steps) assert.equal(state.bodyStates[step.body], 'hidden');
    await scrub(page, 0);
    state = await pageState(page);
    for (const step of motion.steps) assert.equal(state.bodyStates[step.body], 'normal');
    // Playing from the start reaches the end.
    await page.click('#motion-play');
    await page.waitForFunction(() => !window.dismantle.state.motionPlaying &&
                               window.dismantle.state.motionTime > 0 &&
                               window.dismantle.player.time === window.dismantle.player.timeline.duration,
                               null, WAIT);
    noProblems();
  });

  test('a dropped scene is stored and shown; a blocked removal is marked failed with its reason', async () => {
    const text = readFileSync(join(SOURCE_DIR, 'tests/web/fixtures/crate.json'), 'utf8');
    const transfer = await page.evaluateHandle((t) => {
      const dt = new DataTransfer();
      dt.items.add(new File([t], 'crate.json', {type: 'application/json'}));
      return dt;
    }, text);
    await page.dispatchEvent('body', 'dragenter', {dataTransfer: transfer});
    assert.equal(await page.isVisible('#drop-overlay'), true);
    await page.dispatchEvent('body', 'drop', {dataTransfer: transfer});
    await page.waitForFunction(() => window.dismantle.state.viewerReady &&
                               window.dismantle.state.scene.name === 'a block shut in a fixed crate', null, WAIT);
    assert.equal(await page.isVisible('#drop-overlay'), false);
    const stored = (await apiJson(server.url, 'GET', '/v1/scenes')).data.items;
    const shown = (await pageState(page)).sceneId;
    assert.ok(stored.some((x) => x.id === shown && x.name === 'a block shut in a fixed crate'));

    await page.click('#plan-start');
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, WAIT);
    await page.click('#sequence-list li:first-child');
    assert.deepEqual((await pageState(page)).sequence, [1, 8]);
    await page.click('#motion-plan');
    await page.waitForFunction(() => window.dismantle.state.motion !== null, null, WAIT);
    const failed = page.locator('#motion-steps li.failed');
    assert.equal(await failed.count(), 1);
    const reason = await failed.textContent();
    assert.match(reason, /^1 \(block\): no removal found: every straight line is blocked/);
    assert.match(reason, /blocked by 2 \(lid\), 3 \(wall \+x\)/);
    assert.equal(await page.locator('#motion-marks .failed').count(), 1);
    // During its step the blocked block is drawn red; once its step is over it is gone.
    await scrub(page, 100);
    assert.equal(await page.evaluate(() => window.dismantle.view3d.bodies.get(1).material.color.getHex()), 0xd62728);
    await screenshot(page, '05-failed-step');
    await scrub(page, 1000);
    assert.equal((await pageState(page)).bodyStates[1], 'hidden');

    // Delete it again, after the confirmation.
    const options = await page.locator('#scene-select option').count();
    page.once('dialog', (d) => d.accept());
    await page.click('#scene-delete');
    await page.waitForFunction((n) => document.querySelectorAll('#scene-select option').length === n - 1 &&
                               window.dismantle.state.viewerReady, options, WAIT);
    assert.equal((await apiJson(server.url, 'GET', `/v1/scenes/${shown}`)).status, 404);
    assert.notEqual((await pageState(page)).sceneId, shown);
    noProblems();
  });

  test('a scene picked with its OBJ files has each mesh uploaded and named by id; a missing one stores nothing', async () => {
    const meshRequests = [];
    const onRequest = (r) => {
      if (new URL(r.url()).pathname === '/v1/meshes') meshRequests.push(r.url());
    };
    page.on('request', onRequest);
    const before = (await apiJson(server.url, 'GET', '/v1/scenes')).data.items.length;

    // Without 6.obj: the page names it and stores nothing, not even the other meshes.
    const errorsBefore = (await pageState(page)).errors.length;
    await page.setInputFiles('#upload', [BEAM_SCENE, ...BEAM_PARTS.slice(0, 4).map((f) => join(BEAM_DIR, f))]);
    await page.waitForFunction((n) => window.dismantle.state.errors.length > n, errorsBefore, WAIT);
    const error = (await pageState(page)).errors.at(-1);
    assert.equal(error.title, 'Mesh files missing');
    assert.match(error.detail, /names 1 mesh file that was not given with it: 6\.obj\./);
    assert.deepEqual(error.errors.map((e) => e.pointer), ['/bodies/4/shape/file']);
    assert.match(await page.textContent('#errors-list'), /\/bodies\/4\/shape\/file.*6\.obj was not given/);
    assert.deepEqual(meshRequests, []);
    assert.equal((await apiJson(server.url, 'GET', '/v1/scenes')).data.items.length, before);

    // With all five: five uploads, then the scene, shown in 3D.
    await page.setInputFiles('#upload', [BEAM_SCENE, ...BEAM_PARTS.map((f) => join(BEAM_DIR, f))]);
    await page.waitForFunction(() => window.dismantle.state.viewerReady &&
                               window.dismantle.state.scene.name === 'ASAP beam assembly (CAD, 5 parts)', null, WAIT);
    page.off('request', onRequest);
    assert.equal(meshRequests.length, 5);
    assert.equal(await page.isVisible('#errors'), false);
    const {sceneId, uploadedMeshes} = await pageState(page);
    // Content-addressed: each id is the SHA-256 of the file's bytes.
    const sha = (f) => createHash('sha256').update(readFileSync(join(BEAM_DIR, f))).digest('hex');
    assert.deepEqual(uploadedMeshes, Object.fromEntries(BEAM_PARTS.map((f) => [f, sha(f)])));
    const stored = (await apiJson(server.url, 'GET', `/v1/scenes/${sceneId}`)).data;
    assert.deepEqual(stored.bodies.map((b) => [b.id, b.shape.type, b.shape.mesh, b.shape.scale, b.shape.file]),
                     [0, 1, 2, 3, 6].map((id) => [id, 'mesh', sha(`${id}.obj`), 0.01, undefined]));
    assert.equal((await apiJson(server.url, 'GET', '/v1/scenes')).data.items.length, before + 1);
    const drawn = await page.evaluate(() => [...window.dismantle.view3d.bodies.keys()]);
    assert.deepEqual(drawn.sort((a, b) => a - b), [0, 1, 2, 3, 6]);
    await page.click('#plan-start');  // a reason to look at it: the beam's plan, drawn with its graph
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, {timeout: 300000});
    await screenshot(page, '07-asap-beam');
    noProblems();
  });

  test('a plan whose checks could not decide shows them as undecided, in red', async () => {
    // A step budget no check can keep: the root is undecided, so the graph is empty.
    const posted = await apiJson(server.url, 'POST', `/v1/scenes/${scenes.tower}/plans`,
                                 {optimizations: ['C', 'D'], stability: {max_steps: 2}});
    assert.equal(posted.status, 202, JSON.stringify(posted.data));
    let job;
    for (let i = 0; i < 300; ++i) {
      job = (await apiJson(server.url, 'GET', `/v1/jobs/${posted.data.id}`)).data;
      if (job.state !== 'queued' && job.state !== 'running') break;
      await new Promise((r) => setTimeout(r, 100));
    }
    assert.equal(job.state, 'succeeded');
    assert.equal(job.summary.undecided, 1);
    assert.deepEqual(job.summary.undecided_configurations, ['0xf']);
    assert.equal(job.summary.stable_configurations, 0);

    await page.selectOption('#scene-select', scenes.tower);  // shows its newest plan: this one
    await page.waitForFunction(() => !document.querySelector('#plan-undecided').hidden, null, WAIT);
    assert.match(await page.textContent('#plan-undecided'),
                 /^1 configuration could not be decided .* left out of the graph: 0xf$/);
    assert.equal(await page.textContent('td[data-counter="undecided"]'), '1');
    assert.equal(await page.getAttribute('tr:has(td[data-counter="undecided"])', 'class'), 'warn');
    await page.waitForFunction(() => window.dismantle.state.graphReady, null, WAIT);
    assert.equal(await page.textContent('#graph-text'), 'no stable configuration: nothing to draw');
    // Another scene's plan has no such warning.
    await page.selectOption('#scene-select', scenes.experiment2);
    // Its own graph on screen (the tower's was empty): the scene switch is complete.
    await page.waitForFunction((id) => {
      const st = window.dismantle.state;
      return st.sceneId === id && st.graphReady && st.graph && st.graph.nodes > 0;
    }, scenes.experiment2, WAIT);
    assert.equal(await page.isHidden('#plan-undecided'), true);
    noProblems();
  });

  test('cancels a long plan from the page', async () => {
    await page.selectOption('#scene-select', scenes.stacks);
    await page.waitForFunction((id) => window.dismantle.state.sceneId === id && window.dismantle.state.viewerReady,
                               scenes.stacks, WAIT);
    // Without C the 30 bodies would take hours.
    for (const o of ['A', 'B', 'C', 'D']) await page.uncheck(`#optimizations input[value="${o}"]`);
    await page.click('#plan-start');
    await page.waitForFunction(() => window.dismantle.state.progressEvents > 0, null, WAIT);
    const started = Date.now();
    await page.click('#plan-cancel');
    await page.waitForFunction(() => window.dismantle.state.planState === 'cancelled', null, WAIT);
    assert.ok(Date.now() - started < 5000, 'cancelled within 5 s');
    assert.match(await page.textContent('#plan-text'), /cancelled/);
    noProblems();
  });

  test('shows a graph of thousands of nodes while the page keeps answering', async () => {
    await page.check('#optimizations input[value="C"]');
    await page.check('#optimizations input[value="D"]');
    // Long main-thread tasks while the graph loads: the page must not freeze.
    await page.evaluate(() => {
      window.__longTasks = [];
      new PerformanceObserver((list) => window.__longTasks.push(...list.getEntries().map((e) => e.duration)))
          .observe({type: 'longtask'});
    });
    await page.click('#plan-start');
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, WAIT);
    const state = await pageState(page);
    const graph = (await apiJson(server.url, 'GET', `/v1/graphs/${state.graphId}`)).data;
    assert.ok(graph.nodes > 5000, `${graph.nodes} nodes`);
    // The first whole levels, at most 5000 nodes, are drawn; the text says how many of how many.
    assert.ok(state.graphShown > 1000 && state.graphShown <= 5000, `${state.graphShown} shown`);
    assert.match(await page.textContent('#graph-text'),
                 new RegExp(`^${state.graphShown} of ${graph.nodes} configurations`));
    const nodes = await page.evaluate(() => window.dismantle.graphView.counts());
    assert.equal(nodes.nodes, state.graphShown);
    const longest = await page.evaluate(() => Math.max(0, ...window.__longTasks));
    console.log(`longest main-thread task while ${state.graphShown} nodes loaded: ${longest.toFixed(0)} ms`);
    assert.ok(longest < 1500, `longest task ${longest} ms`);
    await screenshot(page, '06-large-graph');
    noProblems();
  });

  test('a removable plan marks exactly the bodies that can come out now, in green', async () => {
    const previous = await startGoal(page, scenes.tower, 'removable');
    assert.equal(await page.isDisabled('#plan-target'), true);
    assert.equal(await page.isDisabled('#plan-motions'), true);
    const job = await goalAnswered(page, server.url, previous);
    assert.equal(job.request.goal, 'removable');
    assert.equal(job.graph, null);
    assert.deepEqual(job.result.from, [1, 2, 3, 4]);
    assert.deepEqual(job.result.removable, [3, 4]);

    assert.equal(await page.textContent('#goal-text'), '2 of 4 bodies can come out now: 3, 4');
    assert.equal(await page.textContent('#step-text'), '');  // nothing to step through
    assert.equal(await page.isDisabled('#step-forward'), true);
    assert.deepEqual(await page.locator('#goal-list li.removable').evaluateAll((els) => els.map((e) => e.dataset.body)),
                     ['3', '4']);
    assert.equal(await page.locator('#goal-list li').count(), 4);
    // In 3D: 3 and 4 marked and drawn in the mark's green, 1 and 2 in their own colours, all present.
    const marks = await page.evaluate(() => window.dismantle.view3d.marks());
    assert.deepEqual(marks, {3: 'removable', 4: 'removable'});
    const green = await page.evaluate(async () => (await import('/assets/scene3d.js')).MARKS.removable.color);
    const colors = await bodyColors(page);
    for (const id of [3, 4]) assert.equal(colors[id].drawn, green, `body ${id}`);
    for (const id of [1, 2]) assert.equal(colors[id].drawn, colors[id].own, `body ${id}`);
    const state = await pageState(page);
    assert.deepEqual(Object.values(state.bodyStates), ['normal', 'normal', 'normal', 'normal']);
    // The counters are the server's; the graph pane says there is no graph.
    const counter = (k) => page.textContent(`#counters [data-counter="${k}"]`);
    assert.equal(await counter('attempts'), String(job.result.counters.attempts));
    assert.equal(await counter('decided_by_statics'), String(job.result.counters.decided_by_statics));
    assert.equal(await counter('undecided'), '0');
    assert.equal(await page.isVisible('#graph-note'), true);
    assert.match(await page.textContent('#graph-note'), /“removable” plan .* makes no graph/);
    assert.deepEqual(await page.evaluate(() => window.dismantle.graphView.counts()), {nodes: 0, edges: 0});
    assert.match(await page.textContent(`#plan-select option[value="${job.id}"]`), / · removable$/);
    await screenshot(page, '08-removable');
    noProblems();
  });

  test('a sequence plan with motions is listed, stepped in 3D and played back', async () => {
    const previous = await startGoal(page, scenes.tower, 'sequence', {motions: true});
    const job = await goalAnswered(page, server.url, previous);
    assert.equal(job.result.found, true);
    assert.deepEqual(job.result.sequence, [3, 2, 4, 1]);
    assert.match(await page.textContent('#goal-text'),
                 /^Found a sequence of 4 removals, each with a motion: 3 → 2 → 4 → 1$/);
    assert.deepEqual(await page.locator('#goal-list li').allTextContents(),
                     ['3 (top block)', '2 (middle block)', '4 (can)', '1 (bottom block)']);
    let state = await pageState(page);
    assert.deepEqual(state.sequence, [3, 2, 4, 1]);
    assert.equal(state.step, 0);

    // Step forward twice: the top and middle blocks are ghosts; back once: only the top one.
    await page.click('#step-forward');
    await page.click('#step-forward');
    state = await pageState(page);
    assert.equal(state.step, 2);
    assert.deepEqual(state.bodyStates, {1: 'normal', 2: 'ghost', 3: 'ghost', 4: 'normal'});
    assert.equal(await page.textContent('#step-text'), 'removed 2 of 4: 2 (middle block)');
    assert.equal(await page.getAttribute('#goal-list li:nth-child(2)', 'class'), 'removal active');
    await page.click('#step-back');
    assert.deepEqual((await pageState(page)).bodyStates, {1: 'normal', 2: 'normal', 3: 'ghost', 4: 'normal'});
    await page.click('#goal-list li:nth-child(4)');  // right after the last removal
    state = await pageState(page);
    assert.equal(state.step, 4);
    assert.deepEqual(state.bodyStates, {1: 'ghost', 2: 'ghost', 3: 'ghost', 4: 'ghost'});
    assert.equal(await page.isDisabled('#step-forward'), true);

    // The motions came with the answer: loaded into the player, one step per removal, in order.
    const motion = await page.evaluate(() => window.dismantle.state.motion);
    assert.equal(motion.jobId, job.id);
    assert.deepEqual(motion.result, job.result.motions);
    assert.deepEqual(motion.result.steps.map((s) => s.body), [3, 2, 4, 1]);
    assert.equal(await page.locator('#motion-steps li').count(), 4);
    assert.equal(await page.locator('#motion-steps li.failed').count(), 0);
    await page.selectOption('#motion-speed', '4');
    await page.click('#motion-play');
    await page.waitForFunction(() => window.dismantle.state.motionTime > 0.3, null, WAIT);
    await page.click('#motion-play');  // pause
    const paused = (await pageState(page)).motionTime;
    await page.waitForTimeout(300);
    assert.equal((await pageState(page)).motionTime, paused);
    await screenshot(page, '09-sequence-motion');
    await page.click('#motion-play');
    await page.waitForFunction(() => !window.dismantle.state.motionPlaying &&
                               window.dismantle.player.time === window.dismantle.player.timeline.duration,
                               null, WAIT);
    state = await pageState(page);
    assert.deepEqual(state.bodyStates, {1: 'hidden', 2: 'hidden', 3: 'hidden', 4: 'hidden'});
    await scrub(page, 0);
    assert.deepEqual((await pageState(page)).bodyStates, {1: 'normal', 2: 'normal', 3: 'normal', 4: 'normal'});
    assert.match(await page.textContent(`#plan-select option[value="${job.id}"]`), / · sequence with motions$/);
    noProblems();
  });

  test('a free plan for the body picked in 3D lists the removals that free it and marks it', async () => {
    await startGoal(page, scenes.tower, 'graph');  // back to the full assembly, nothing picked
    await page.waitForFunction(() => window.dismantle.state.planState === 'succeeded' &&
                               window.dismantle.state.graphReady, null, WAIT);
    await page.selectOption('#plan-goal', 'free');
    assert.equal(await page.isEnabled('#plan-target'), true);
    // Picking the bottom block fills in the target.
    const at = await page.evaluate(() => window.dismantle.view3d.screenPoint(1));
    await page.mouse.click(at.x, at.y);
    await page.waitForFunction(() => window.dismantle.state.selectedBody === 1, null, WAIT);
    assert.equal(await page.inputValue('#plan-target'), '1');
    await page.uncheck('#plan-motions');
    assert.equal(await shownGoal(page), null);  // a graph is shown
    await page.click('#plan-start');
    const job = await goalAnswered(page, server.url, null);
    assert.equal(job.request.target, 1);
    assert.equal(job.result.found, true);
    assert.deepEqual(job.result.removals, [3, 2]);

    assert.equal(await page.textContent('#goal-text'),
                 'Free 1 (bottom block) by removing 3 (top block), 2 (middle block) first (2 removals).');
    assert.deepEqual(await page.locator('#goal-list li').allTextContents(),
                     ['3 (top block)', '2 (middle block)', '1 (bottom block): the target, free now']);
    assert.deepEqual(await page.evaluate(() => window.dismantle.view3d.marks()), {1: 'target'});
    const magenta = await page.evaluate(async () => (await import('/assets/scene3d.js')).MARKS.target.color);
    assert.equal((await bodyColors(page))[1].drawn, magenta);
    // Stepped like a sequence: the removals, then the target itself.
    await page.click('#step-forward');
    await page.click('#step-forward');
    let state = await pageState(page);
    assert.deepEqual(state.bodyStates, {1: 'normal', 2: 'ghost', 3: 'ghost', 4: 'normal'});
    await page.click('#step-forward');
    assert.equal(await page.textContent('#step-text'), 'removed 3 of 3: 1 (bottom block), the target');
    state = await pageState(page);
    assert.deepEqual(state.bodyStates, {1: 'ghost', 2: 'ghost', 3: 'ghost', 4: 'normal'});
    assert.equal(state.hasMotion, false);  // none asked
    assert.match(await page.textContent(`#plan-select option[value="${job.id}"]`), / · free 1$/);
    await screenshot(page, '10-free');
    noProblems();
  });

  test('an earlier goal plan picked from the list is shown again, with its motions', async () => {
    const jobs = (await apiJson(server.url, 'GET', `/v1/jobs?scene=${scenes.tower}&page_size=100`)).data.items;
    const sequence = jobs.find((j) => j.request.goal === 'sequence');
    await page.selectOption('#plan-select', sequence.id);
    await page.waitForFunction((id) => window.dismantle.state.goalReady &&
                               window.dismantle.state.goal.jobId === id, sequence.id, WAIT);
    const state = await pageState(page);
    assert.deepEqual(state.sequence, [3, 2, 4, 1]);
    assert.equal(state.hasMotion, true);
    assert.deepEqual(await page.evaluate(() => window.dismantle.view3d.marks()), {});
    noProblems();
  });

  test('a free plan sent without a target shows the invalid field by pointer', async () => {
    const plans = async () => (await apiJson(server.url, 'GET', `/v1/jobs?scene=${scenes.tower}&page_size=100`))
        .data.items.length;
    const before = await plans();
    const errorsBefore = (await pageState(page)).errors.length;
    await page.selectOption('#plan-goal', 'free');
    await page.fill('#plan-target', '');
    await page.click('#plan-start');
    await page.waitForSelector('#errors:not([hidden])', WAIT);
    assert.match(await page.textContent('#errors-title'), /^Plan: Invalid input \(422\)$/);
    assert.match(await page.textContent('#errors-list'), /^\/target is required with "goal": "free"/);
    const errors = (await pageState(page)).errors.slice(errorsBefore);
    assert.equal(errors.length, 1);
    assert.deepEqual(errors[0].errors.map((e) => e.pointer), ['/target']);
    assert.equal(await plans(), before);
    assert.equal(await page.isEnabled('#plan-start'), true);
    await page.click('#errors-close');
    // Chromium logs the 422 as a failed resource; it was provoked here.
    problems.splice(0);
  });
});
