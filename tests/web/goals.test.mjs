// The viewer's account of plan goals in node: the request fields, the plan labels and what each
// answer says, on answers shaped as the server sends them (tower.json: boxes 1, 2, 3 stacked,
// the can 4 beside them).

import assert from 'node:assert/strict';
import {test} from 'node:test';

import {describeAnswer, goalFields, goalOf, hasAnswer, planLabel} from '../../web/goals.js';

const counters = (more = {}) => ({
  attempts: 5, evaluated: 5, stable_configurations: 3, decided_by_statics: 2, undecided: 0,
  undecided_configurations: [], wall_seconds: 0.03, truncated: false, truncated_reason: '', ...more,
});
const names = {1: 'bottom block', 2: 'middle block', 3: 'top block', 4: 'can'};
const label = (id) => `${id} (${names[id]})`;

test('the form sends only the goal fields its goal uses', () => {
  assert.deepEqual(goalFields({goal: 'graph', target: '2', motions: true}), {goal: 'graph'});
  assert.deepEqual(goalFields({goal: 'removable', target: '2', motions: true}), {goal: 'removable'});
  assert.deepEqual(goalFields({goal: 'sequence', target: '2', motions: true}), {goal: 'sequence', motions: true});
  assert.deepEqual(goalFields({goal: 'free', target: ' 2 ', motions: false}), {goal: 'free', target: 2, motions: false});
  // An empty target is left for the server to refuse by pointer.
  assert.deepEqual(goalFields({goal: 'free', target: '', motions: false}), {goal: 'free', motions: false});
});

test('plan jobs are labelled with their goal; older plans are graphs', () => {
  const at = '2026-12-17T05:20:32.505Z';
  assert.equal(goalOf({request: {optimizations: ['A']}}), 'graph');
  assert.equal(planLabel({created_at: at, graph: 'g', summary: {optimizations: 'ABCD'}, state: 'succeeded'}),
               '2026-12-17 05:20:32 · graph · ABCD');
  const free = {created_at: at, state: 'truncated', graph: null, request: {goal: 'free', target: 1, motions: true},
                result: {goal: 'free', found: false, target: 1, removals: [], counters: counters()}};
  assert.equal(planLabel(free), '2026-12-17 05:20:32 · free 1 with motions · not found · truncated');
  assert.equal(hasAnswer(free), true);
  assert.equal(hasAnswer({request: {goal: 'sequence'}, state: 'failed', graph: null, result: null}), false);
  assert.equal(hasAnswer({request: {goal: 'graph'}, state: 'failed', graph: null}), false);
});

test('a removable answer counts, lists and marks the bodies, undecided rests apart', () => {
  const answer = describeAnswer({
    goal: 'removable', from: [1, 2, 3, 4], from_verdict: 'stable', removable: [3],
    verdicts: [{body: 1, rest: 'unstable'}, {body: 2, rest: 'unstable'}, {body: 3, rest: 'stable'},
               {body: 4, rest: 'undecided'}],
    counters: counters({undecided: 1}),
  }, {label});
  assert.equal(answer.headline, '1 of 4 bodies can come out now: 3');
  assert.deepEqual(answer.marks, {3: 'removable', 4: 'undecided'});
  assert.deepEqual(answer.items.map((i) => i.kind), ['unstable', 'unstable', 'removable', 'undecided']);
  assert.equal(answer.items[2].text, '3 (top block): comes out: the rest stays stable');
  assert.deepEqual(answer.notes, ['The rest without 1 body could not be decided, so it is not counted as removable: 4.']);
  assert.equal(answer.steps, null);

  const none = describeAnswer({goal: 'removable', from: [2, 3], from_verdict: 'unstable', removable: [],
                               verdicts: [{body: 2, rest: 'unstable'}, {body: 3, rest: 'unstable'}],
                               counters: counters()});
  assert.equal(none.headline, 'None of the 2 bodies can come out now.');
  assert.deepEqual(none.notes, ['The configuration asked about (2, 3) is not stable itself.']);
});

test('sequence and free answers give their steps; not found and truncated say so', () => {
  const seq = describeAnswer({goal: 'sequence', found: true, sequence: [3, 2, 4, 1], counters: counters()},
                             {label, motions: true});
  assert.equal(seq.headline, 'Found a sequence of 4 removals, each with a motion: 3 → 2 → 4 → 1');
  assert.deepEqual(seq.steps, [3, 2, 4, 1]);

  const free = describeAnswer({goal: 'free', found: true, target: 1, removals: [3, 2], counters: counters()}, {label});
  assert.deepEqual(free.steps, [3, 2, 1]);
  assert.deepEqual(free.marks, {1: 'target'});
  assert.equal(free.items.at(-1).text, '1 (bottom block): the target, free now');
  const now = describeAnswer({goal: 'free', found: true, target: 4, removals: [], counters: counters()}, {label});
  assert.equal(now.headline, '4 (can) can come out right away.');

  const cut = describeAnswer({
    goal: 'sequence', found: false, sequence: [],
    counters: counters({truncated: true, truncated_reason: 'configuration budget reached (max_configurations)'}),
  });
  assert.equal(cut.found, false);
  assert.equal(cut.headline, 'No sequence found.');
  assert.deepEqual(cut.notes, ['The search was truncated: configuration budget reached (max_configurations). ' +
                               'A search cut short proves nothing: there may still be an answer.']);
  const blocked = describeAnswer({goal: 'free', found: false, target: 1, removals: [], counters: counters()},
                                 {label, motions: true});
  assert.equal(blocked.headline, '1 (bottom block) cannot be freed.');
  assert.match(blocked.notes[0], /with a motion for each removal/);
  assert.deepEqual(blocked.steps, []);
  // The server's reason, when it gives one, is what the page says.
  const said = describeAnswer({goal: 'sequence', found: false, sequence: [], counters: counters(),
                               reason: 'no complete sequence exists through stable configurations with ' +
                                       'a motion for every removal (1 removal with a stable rest had no motion)'},
                              {label, motions: true});
  assert.equal(said.notes[0], 'No complete sequence exists through stable configurations with a motion for ' +
                              'every removal (1 removal with a stable rest had no motion).');
});
