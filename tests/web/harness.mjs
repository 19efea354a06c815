// The browser tests' fixtures: the real `dismantle serve` on port 0 with a temporary database,
// Debian's Chromium driven by playwright-core, and helpers over the API.

import {spawn} from 'node:child_process';
import {mkdtempSync, mkdirSync, readFileSync, rmSync} from 'node:fs';
import {tmpdir} from 'node:os';
import {dirname, join, resolve} from 'node:path';
import {fileURLToPath} from 'node:url';
import {chromium} from 'playwright-core';

export const SOURCE_DIR = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
export const BINARY = process.env.DISMANTLE_BIN || join(SOURCE_DIR, 'build/dismantle');
export const ARTIFACTS = process.env.WEB_ARTIFACTS || join(SOURCE_DIR, 'build/web-artifacts');
export const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';

/** Starts the server; resolves with {url, stop()} once it prints its address. */
export async function startServer(extraArgs = []) {
  const dir = mkdtempSync(join(tmpdir(), 'dismantle-web-'));
  const child = spawn(BINARY, ['serve', '--port', '0', '--db', join(dir, 'test.db'), '--workers', '2',
                               '--no-access-log', ...extraArgs],
                      {cwd: SOURCE_DIR, stdio: ['ignore', 'pipe', 'pipe']});
  let stderr = '';
  child.stderr.on('data', (d) => (stderr += d));
  const url = await new Promise((ok, fail) => {
    let out = '';
    const timer = setTimeout(() => fail(new Error(`server did not start: ${stderr}`)), 30000);
    child.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/serving on (http:\/\/[^/\s]+)\//);
      if (m) {
        clearTimeout(timer);
        ok(m[1]);
      }
    });
    child.on('exit', (code) => fail(new Error(`server exited ${code}: ${stderr}`)));
  });
  return {
    url,
    stderr: () => stderr,
    async stop() {
      const exited = new Promise((r) => child.on('exit', r));
      child.kill('SIGTERM');
      await exited;
      rmSync(dir, {recursive: true, force: true});
    },
  };
}

export async function launchBrowser() {
  return chromium.launch({
    executablePath: CHROMIUM,
    args: ['--no-sandbox', '--enable-unsafe-swiftshader', '--disable-background-networking',
           '--disable-component-update', '--disable-sync', '--no-first-run', '--disable-quic'],
  });
}

/**
 * A page that records console errors, page errors and failed responses in `problems`. The
 * graph's renderer warns about nothing we do; anything else at level error is a failure.
 */
export async function openPage(browser, url) {
  const page = await browser.newPage({viewport: {width: 1400, height: 900}});
  const problems = [];
  page.on('console', (m) => {
    if (m.type() === 'error') problems.push(`console: ${m.text()}`);
  });
  page.on('pageerror', (e) => problems.push(`pageerror: ${e.message}`));
  page.on('response', (r) => {
    // 4xx answers the page provokes on purpose (a bad upload) are not failures.
    if (r.status() >= 500) problems.push(`HTTP ${r.status()} ${r.url()}`);
  });
  await page.goto(url);
  return {page, problems};
}

export async function screenshot(page, name) {
  mkdirSync(ARTIFACTS, {recursive: true});
  const path = join(ARTIFACTS, `${name}.png`);
  await page.screenshot({path});
  return path;
}

/** JSON over the API from the test itself (node's fetch); `token` is sent as a bearer token. */
export async function apiJson(base, method, path, body, {token} = {}) {
  const init = {method, headers: token ? {Authorization: `Bearer ${token}`} : {}};
  if (body !== undefined) {
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
    init.headers['Content-Type'] = 'application/json';
  }
  const r = await fetch(base + path, init);
  const text = await r.text();
  return {status: r.status, headers: r.headers, data: text ? JSON.parse(text) : null};
}

export function example(name) {
  return readFileSync(join(SOURCE_DIR, 'examples', name), 'utf8');
}

/** Stores an example scene; returns its id. */
export async function storeExample(base, name, {token} = {}) {
  const r = await apiJson(base, 'POST', '/v1/scenes', example(name), {token});
  if (r.status !== 201) throw new Error(`storing ${name}: ${r.status} ${JSON.stringify(r.data)}`);
  return r.data.id;
}

/** The state the page exposes (window.dismantle.state), without the big documents. */
export function pageState(page) {
  return page.evaluate(() => {
    const {scene, contacts, graph, motion, ...rest} = window.dismantle.state;
    return {...rest, hasMotion: !!motion, bodyStates: window.dismantle.view3d.bodyStates()};
  });
}
