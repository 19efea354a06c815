// The viewer's reader of server-sent events (web/sse.js) in node: the stream as the server
// writes it, cut anywhere, with comments, CRLF line ends and multi-line data.

import assert from 'node:assert/strict';
import {test} from 'node:test';

import {EventStreamParser} from '../../web/sse.js';

const STREAM = 'event: state\ndata: {"state":"running"}\n\n: keep-alive\n\n' +
    'event: progress\ndata: {"level":2,"levels":4}\n\nevent: done\ndata: {"state":"succeeded"}\n\n';

function parse(chunks) {
  const events = [];
  const parser = new EventStreamParser((e) => events.push([e.type, e.data]));
  for (const c of chunks) parser.push(c);
  parser.end();
  return events;
}

const EXPECTED = [['state', '{"state":"running"}'], ['progress', '{"level":2,"levels":4}'],
                  ['done', '{"state":"succeeded"}']];

test('events of the job stream, whole or cut at every character', () => {
  assert.deepEqual(parse([STREAM]), EXPECTED);
  for (let i = 1; i < STREAM.length; i++) {
    assert.deepEqual(parse([STREAM.slice(0, i), STREAM.slice(i)]), EXPECTED, `cut at ${i}`);
  }
  assert.deepEqual(parse([...STREAM]), EXPECTED);
});

test('CRLF and CR line ends, multi-line data, no space after the colon, a BOM', () => {
  const crlf = STREAM.replace(/\n/g, '\r\n');
  assert.deepEqual(parse([crlf]), EXPECTED);
  for (let i = 1; i < crlf.length; i++) assert.deepEqual(parse([crlf.slice(0, i), crlf.slice(i)]), EXPECTED);
  assert.deepEqual(parse([STREAM.replace(/\n/g, '\r')]), EXPECTED);
  assert.deepEqual(parse(['\ufeffdata:a\ndata:  b\n\n']), [['message', 'a\n b']]);
  // No data: no event; a field with no colon is a field with an empty value.
  assert.deepEqual(parse(['event: x\n\ndata\n\n']), [['message', '']]);
});

test('an event not ended by a blank line is dropped at the end of the stream', () => {
  assert.deepEqual(parse(['event: progress\ndata: {}\n\nevent: done\ndata: {}\n']), [['progress', '{}']]);
});
