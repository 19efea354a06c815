// The viewer's pure parts in node: configuration masks and the motion timeline.

import assert from 'node:assert/strict';
import {test} from 'node:test';

import {childMasks, maskAfter, parentMasks} from '../../web/masks.js';
import {buildTimeline, EXIT_SECONDS, FAIL_SECONDS, frameAt, poseOnPath, slerp} from '../../web/motion.js';

test('children and parents of a mask are the present masks one body away', () => {
  const present = new Set(['0x7', '0x3', '0x5', '0x1']);
  assert.deepEqual(childMasks('0x7', present), ['0x5', '0x3']);  // removing bit 1, then bit 2; 0x6 absent
  assert.deepEqual(parentMasks('0x1', '0x7', present), ['0x3', '0x5']);
  assert.deepEqual(parentMasks('0x7', '0x7', present), []);
  // Bit 63 still works (BigInt, not float).
  const high = '0x8000000000000001';
  assert.deepEqual(childMasks(high, new Set(['0x1', '0x8000000000000000'])), ['0x8000000000000000', '0x1']);
});

test('maskAfter removes bodies by id through the bit order of the graph', () => {
  assert.equal(maskAfter('0xf', [1, 2, 3, 4], [3, 2]), '0x9');
  assert.equal(maskAfter('0xf', [1, 2, 3, 4], []), '0xf');
  assert.throws(() => maskAfter('0xf', [1, 2, 3, 4], [7]), /body 7/);
});

test('slerp interpolates unit quaternions along the short arc', () => {
  const identity = [1, 0, 0, 0];
  const z90 = [Math.SQRT1_2, 0, 0, Math.SQRT1_2];
  const half = slerp(identity, z90, 0.5);
  assert.ok(Math.abs(half[0] - Math.cos(Math.PI / 8)) < 1e-12);
  assert.ok(Math.abs(half[3] - Math.sin(Math.PI / 8)) < 1e-12);
  // -q is the same rotation: still the short way.
  const neg = slerp(identity, z90.map((v) => -v), 0.5);
  assert.ok(Math.abs(Math.abs(neg[3]) - Math.sin(Math.PI / 8)) < 1e-12);
});

const path = (z0, z1, t1) => [
  {t: 0, position: [0, 0, z0], orientation: [1, 0, 0, 0]},
  {t: t1, position: [0, 0, z1], orientation: [1, 0, 0, 0]},
];

test('the timeline runs each step after the other, a failed one for a fixed time', () => {
  const result = {steps: [
    {body: 3, found: true, method: 'straight', path: path(0.25, 0.35, 1.0)},
    {body: 2, found: false, reason: 'blocked', blocked_by: [1]},
    {body: 1, found: true, method: 'rrt', path: path(0.05, 0.3, 2.5)},
  ]};
  const tl = buildTimeline(result, 0.5);
  assert.equal(tl.steps[0].start, 0);
  assert.equal(tl.steps[0].duration, 1.0 + EXIT_SECONDS);
  assert.equal(tl.steps[1].duration, FAIL_SECONDS);
  assert.ok(tl.steps[1].start > tl.steps[0].start + tl.steps[0].duration);
  assert.equal(tl.duration, tl.steps[2].start + tl.steps[2].duration);
  assert.deepEqual(tl.steps[0].exitDir, [0, 0, 1]);

  let f = frameAt(tl, 0.5);
  assert.equal(f.index, 0);
  assert.equal(f.bodies[3].state, 'moving');
  assert.ok(Math.abs(f.bodies[3].position[2] - 0.3) < 1e-12);
  assert.equal(f.bodies[2].state, 'home');
  f = frameAt(tl, tl.steps[1].start + 0.1);
  assert.equal(f.bodies[3].state, 'gone');
  assert.equal(f.bodies[2].state, 'failed');
  assert.equal(f.index, 1);
  // After the path the body is carried on along its last direction while it fades.
  f = frameAt(tl, 1.0 + EXIT_SECONDS / 2);
  assert.ok(f.bodies[3].position[2] > 0.35);
  assert.ok(f.bodies[3].opacity > 0 && f.bodies[3].opacity < 1);
  f = frameAt(tl, tl.duration);
  for (const id of [1, 2, 3]) assert.equal(f.bodies[id].state, 'gone');
  f = frameAt(tl, 0);
  assert.equal(f.bodies[1].state, 'home');
});

test('poseOnPath clamps to the ends and interpolates between waypoints', () => {
  const p = [
    {t: 0, position: [0, 0, 0], orientation: [1, 0, 0, 0]},
    {t: 1, position: [1, 0, 0], orientation: [1, 0, 0, 0]},
    {t: 3, position: [1, 2, 0], orientation: [1, 0, 0, 0]},
  ];
  assert.deepEqual(poseOnPath(p, -1).position, [0, 0, 0]);
  assert.deepEqual(poseOnPath(p, 2).position, [1, 1, 0]);
  assert.deepEqual(poseOnPath(p, 9).position, [1, 2, 0]);
});
