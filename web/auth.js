// The API token, for a server started with --auth-token-file: kept in sessionStorage for this
// tab, asked for in a small dialog when the server answers 401 (WWW-Authenticate: Bearer), and
// shown in the header by a button that replaces or forgets it. A server without tokens never
// asks, and then none of this shows.

const TOKEN_KEY = 'dismantle.token';

/** What the tests read (window.dismantle.auth): dialogs shown, and whether a token was asked for. */
export const authState = {prompts: 0, challenged: false};

const listeners = new Set();

function storage() {
  try {
    return window.sessionStorage;
  } catch {
    return null;  // storage disabled: the token lives in memory only
  }
}

let memoryToken = '';

export function getToken() {
  const s = storage();
  return (s ? s.getItem(TOKEN_KEY) : memoryToken) || '';
}

export function setToken(token) {
  const s = storage();
  if (s) {
    if (token) s.setItem(TOKEN_KEY, token);
    else s.removeItem(TOKEN_KEY);
  } else {
    memoryToken = token || '';
  }
  updateButton();
  for (const fn of listeners) fn(getToken());
}

export function forgetToken() {
  setToken('');
}

/** `fn(token)` after each change of the token ('' when forgotten). */
export function onTokenChange(fn) {
  listeners.add(fn);
  return () => listeners.delete(fn);
}

/** The server asked for a token: from now on the header shows the token button. */
export function noteChallenge() {
  authState.challenged = true;
  updateButton();
}

const $ = (id) => document.getElementById(id);

function updateButton() {
  const button = typeof document === 'undefined' ? null : $('token-button');
  if (!button) return;
  const token = getToken();
  button.hidden = !token && !authState.challenged;
  button.classList.toggle('missing', !token);
  button.textContent = token ? 'Token ✓' : 'Token needed';
  button.title = token ? 'an API token is set for this tab: replace or forget it'
                       : 'this server needs an API token: enter it';
}

let open = null;  // the promise of the dialog on screen, shared by every request that waits on it

/**
 * Shows the token dialog. `error` is a line in red above the input (the server's reason a token
 * was refused); `manage` adds a "Forget token" button. Resolves with the token entered, null
 * when cancelled, or 'forget'. Asked while it is open, it answers the same.
 */
export function askToken({error = '', manage = false} = {}) {
  if (open) {
    if (error) showDialogError(error);
    return open;
  }
  const dialog = $('token-dialog');
  const form = $('token-form');
  const input = $('token-input');
  authState.prompts++;
  input.value = '';
  showDialogError(error);
  $('token-forget').hidden = !manage || !getToken();
  open = new Promise((resolve) => {
    const finish = (value) => {
      form.removeEventListener('submit', onSubmit);
      $('token-cancel').removeEventListener('click', onCancel);
      $('token-forget').removeEventListener('click', onForget);
      dialog.removeEventListener('cancel', onEscape);
      if (dialog.open) dialog.close();
      input.value = '';
      open = null;
      resolve(value);
    };
    const onSubmit = (e) => {
      e.preventDefault();
      const token = input.value.trim().replace(/^bearer\s+/i, '');
      if (!token) {
        showDialogError('Enter the token, or Cancel.');
        input.focus();
        return;
      }
      finish(token);
    };
    const onCancel = () => finish(null);
    const onForget = () => finish('forget');
    const onEscape = (e) => {
      e.preventDefault();
      finish(null);
    };
    form.addEventListener('submit', onSubmit);
    $('token-cancel').addEventListener('click', onCancel);
    $('token-forget').addEventListener('click', onForget);
    dialog.addEventListener('cancel', onEscape);
  });
  dialog.showModal();
  input.focus();
  return open;
}

function showDialogError(text) {
  const line = $('token-error');
  line.textContent = text;
  line.hidden = !text;
}

/** The header button: enter a token, or replace or forget the one set. */
export function wireTokenButton({onEntered} = {}) {
  updateButton();
  $('token-button').addEventListener('click', async () => {
    const answer = await askToken({manage: true});
    if (answer === 'forget') forgetToken();
    else if (answer) {
      setToken(answer);
      if (onEntered) onEntered(answer);
    }
  });
}
