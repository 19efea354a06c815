// The viewer's only door to the server: JSON over fetch, problem+json turned into ApiError.

/** An error answer of the API (RFC 9457 problem details), or a network failure (status 0). */
export class ApiError extends Error {
  constructor(status, problem) {
    super(problem.detail || problem.title || `HTTP ${status}`);
    this.status = status;
    this.title = problem.title || `HTTP ${status}`;
    this.detail = problem.detail || '';
    // [{pointer, detail}] for invalid input: shown field by field.
    this.errors = Array.isArray(problem.errors) ? problem.errors : [];
  }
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
  let response;
  try {
    response = await fetch(path, init);
  } catch (e) {
    throw new ApiError(0, {title: 'Server unreachable', detail: String(e.message || e)});
  }
  const text = await response.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = {detail: text.slice(0, 200)};
    }
  }
  if (!response.ok) throw new ApiError(response.status, data || {});
  return {data, headers: response.headers, status: response.status};
}

export const api = {
  get: async (path) => (await request('GET', path)).data,
  post: (path, body) => request('POST', path, body),
  /** POSTs raw bytes (an ArrayBuffer), e.g. a mesh file to /v1/meshes?format=obj. */
  postBytes: (path, bytes) => request('POST', path, bytes),
  del: (path) => request('DELETE', path),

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
