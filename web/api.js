// The viewer's only door to the server: JSON over fetch, problem+json turned into ApiError. A
// server started with API tokens answers 401 (WWW-Authenticate: Bearer) until a token comes
// with the request: then the token dialog asks for one (web/auth.js), the request is sent again
// with it, and every later request carries it. Event streams are read with fetch too, so they
// carry it as well.

import {askToken, getToken, noteChallenge, setToken} from '/assets/auth.js';
import {EventStreamParser} from '/assets/sse.js';

/** An error answer of the API (RFC 9457 problem details), or a network failure (status 0). */
export class ApiError extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.type = problem.type || '';
    this.title = problem.title || `HTTP ${status}`;
    this.detail = problem.detail || '';
    // [{pointer, detail}] for invalid input: shown field by field.
    this.errors = Array.isArray(problem.errors) ? problem.errors : [];
  }
}

/** 401 answers whose token dialog was cancelled: no token was given for them. */
const cancelled = new WeakSet();

function isBearerChallenge(response) {
  return response.status === 401 && /^\s*bearer\b/i.test(response.headers.get('WWW-Authenticate') || '');
}

/** The problem document of an error answer (read from a copy: the caller may read it too). */
async function problemOf(response) {
  const text = await response.clone().text().catch(() => '');
  if (!text) return {};
  try {
    return JSON.parse(text);
  } catch {
    return {detail: text.slice(0, 200)};
  }
}

/**
 * fetch() with the API token: sends it when one is set; when the server asks for one (401,
 * Bearer), shows the token dialog and sends the request again with the token entered, until the
 * server takes it or the dialog is cancelled (then the 401 answer is returned). A token the
 * server refuses is forgotten, and the dialog shows why. Network failures throw ApiError(0).
 */
export async function apiFetch(path, init = {}) {
  for (;;) {
    const used = getToken();
    const headers = new Headers(init.headers || {});
    if (used) headers.set('Authorization', `Bearer ${used}`);
    let response;
    try {
      response = await fetch(path, {...init, headers});
    } catch (e) {
      if (e && e.name === 'AbortError') throw e;
      throw new ApiError(0, {title: 'Server unreachable', detail: String(e.message || e)});
    }
    if (!isBearerChallenge(response)) return response;
    noteChallenge();
    const now = getToken();
    if (now && now !== used) continue;  // another request's dialog has set a new token meanwhile
    let error = '';
    if (used) {
      const problem = await problemOf(response);
      error = `That token was refused: ${problem.detail || problem.title || 'HTTP 401'}`;
      if (getToken() === used) setToken('');
    }
    const answer = await askToken({error});
    if (!answer || answer === 'forget') {
      cancelled.add(response);
      return response;
    }
    if (getToken() !== answer) setToken(answer);
  }
}

/** The ApiError of an error answer, with what to do about a missing or read-only token. */
async function errorOf(response) {
  const problem = await problemOf(response);
  if (cancelled.has(response)) {
    return new ApiError(401, {
      type: problem.type, title: 'API token needed',
      detail: 'This server needs an API token and none was given (the token dialog was cancelled). ' +
              'Enter it with the “Token needed” button at the top right, then try again.',
    });
  }
  if (response.status === 403 && problem.type === 'urn:dismantle:problem:forbidden') {
    return new ApiError(403, {
      ...problem,
      detail: `${(problem.detail || 'not allowed with this token').replace(/\.?$/, '.')} ` +
              'Replace the token (the Token button at the top right) with a write token to change anything.',
    });
  }
  return new ApiError(response.status, problem);
}

async function request(method, path, body, headers = {}) {
  const init = {method, headers: {Accept: 'application/json', ...headers}};
  if (body instanceof ArrayBuffer) {
    init.body = body;
    init.headers['Content-Type'] = 'application/octet-stream';
  } else if (body !== undefined) {
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
    init.headers['Content-Type'] = 'application/json';
  }
  const response = await apiFetch(path, init);
  if (!response.ok) throw await errorOf(response);
  const text = await response.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = {detail: text.slice(0, 200)};
    }
  }
  return {data, headers: response.headers, status: response.status};
}

/**
 * Reads the event stream at `path` (text/event-stream) with fetch, which sends the token as
 * EventSource cannot, and calls `onEvent({type, data})` for each event. Returns {close(), ended}:
 * `ended` resolves when the server ends the stream, rejects on an error answer (ApiError) or a
 * broken connection, and resolves quietly once close() was called.
 */
function openEvents(path, onEvent) {
  const controller = new AbortController();
  let closed = false;
  const ended = (async () => {
    const response = await apiFetch(path, {headers: {Accept: 'text/event-stream'}, cache: 'no-store',
                                           signal: controller.signal});
    if (!response.ok) throw await errorOf(response);
    const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
    const parser = new EventStreamParser((event) => {
      if (!closed) onEvent(event);
    });
    for (;;) {
      const {value, done} = await reader.read();
      if (done || closed) break;
      parser.push(value);
    }
    parser.end();
  })().catch((e) => {
    if (!closed) throw e;
  });
  return {
    ended,
    close() {
      if (closed) return;
      closed = true;
      controller.abort();
    },
  };
}

export const api = {
  get: async (path) => (await request('GET', path)).data,
  post: (path, body) => request('POST', path, body),
  /** POSTs raw bytes (an ArrayBuffer), e.g. a mesh file to /v1/meshes?format=obj. */
  postBytes: (path, bytes) => request('POST', path, bytes),
  del: (path) => request('DELETE', path),
  events: openEvents,

  /** Every item of a paged listing (page_token / next_page_token), up to `limit` items. */
  async getAll(path, {pageSize = 1000, limit = Infinity, onPage} = {}) {
    const items = [];
    let token = '';
    const sep = path.includes('?') ? '&' : '?';
    do {
      const page = await api.get(
          `${path}${sep}page_size=${pageSize}${token ? `&page_token=${encodeURIComponent(token)}` : ''}`);
      items.push(...page.items);
      if (onPage) onPage(page, items.length);
      token = page.next_page_token || '';
    } while (token && items.length < limit);
    return items;
  },
};

/** The id at the end of a Location header ("/v1/jobs/abc" -> "abc"). */
export function idFromLocation(headers) {
  const location = headers.get('Location') || '';
  return location.slice(location.lastIndexOf('/') + 1);
}
