// A parser of the text/event-stream format (server-sent events, as the HTML standard reads it),
// for streams read with fetch(), which, unlike EventSource, can send an Authorization header.
// Pure (no DOM, no fetch), so node tests it.

/**
 * Feed it the stream's text in chunks as they arrive (`push`), and `end()` at the end; each
 * complete event (a blank line ends one) is passed to `onEvent({type, data, id})`. Comment lines
 * (": keep-alive") and events without data are skipped, as EventSource does; `retry:` is ignored.
 */
export class EventStreamParser {
  constructor(onEvent) {
    this.onEvent = onEvent;
    this.buffer = '';
    this.first = true;  // a byte order mark may start the stream
    this.lastId = '';
    this.afterCR = false;
    this._reset();
  }

  _reset() {
    this.type = '';
    this.data = [];
    this.hasData = false;
  }

  push(text) {
    if (!text) return;
    if (this.afterCR && text[0] === '\n') text = text.slice(1);  // the \n of a \r\n cut in two
    this.afterCR = false;
    this.buffer += text;
    if (this.first && this.buffer.length) {
      if (this.buffer.charCodeAt(0) === 0xfeff) this.buffer = this.buffer.slice(1);
      this.first = false;
    }
    // Lines end with \r\n, \n or \r.
    let start = 0;
    for (let i = 0; i < this.buffer.length; i++) {
      const c = this.buffer[i];
      if (c !== '\n' && c !== '\r') continue;
      this._line(this.buffer.slice(start, i));
      if (c === '\r') {
        if (i + 1 === this.buffer.length) this.afterCR = true;
        else if (this.buffer[i + 1] === '\n') i++;
      }
      start = i + 1;
    }
    this.buffer = this.buffer.slice(start);
  }

  /** The stream ended: an event not closed by a blank line is dropped, as EventSource does. */
  end() {
    this.buffer = '';
    this._reset();
  }

  _line(line) {
    if (line === '') {
      if (this.hasData) {
        const event = {type: this.type || 'message', data: this.data.join('\n'), id: this.lastId};
        this._reset();
        this.onEvent(event);
      } else {
        this._reset();
      }
      return;
    }
    if (line[0] === ':') return;
    const colon = line.indexOf(':');
    const field = colon < 0 ? line : line.slice(0, colon);
    let value = colon < 0 ? '' : line.slice(colon + 1);
    if (value[0] === ' ') value = value.slice(1);
    if (field === 'event') this.type = value;
    else if (field === 'data') this.data.push(value), (this.hasData = true);
    else if (field === 'id' && !value.includes('\0')) this.lastId = value;
  }
}
