// Plans with a goal (POST /v1/scenes/{id}/plans with "goal"): the fields the plan form sends,
// how a plan job is labelled, and what a goal's answer (the job's "result") says, as plain data
// that the page puts on screen. No DOM and no imports, so the tests run it in node as well.

/** The goals a plan answers, in the order the form offers them; "graph" is the default. */
export const GOALS = ['graph', 'sequence', 'free', 'removable'];

/** Only "free" names a target body. */
export const usesTarget = (goal) => goal === 'free';

/** Only "sequence" and "free" can require a motion for every removal. */
export const usesMotions = (goal) => goal === 'sequence' || goal === 'free';

/** The goal of plan job `job`; plans stored before there were goals made graphs. */
export function goalOf(job) {
  return (job.request && job.request.goal) || (job.result && job.result.goal) || 'graph';
}

/** Whether plan job `job` has something to show: its graph, or its goal's answer. */
export function hasAnswer(job) {
  return goalOf(job) === 'graph' ? !!job.graph : !!(job.result && job.result.goal);
}

/**
 * The goal fields of a plan request from the form: `goal`, `target` (the input's text) and
 * `motions` (the checkbox). Fields the goal does not use are left out; an empty target is left
 * out too, so the server says it is required.
 */
export function goalFields({goal, target, motions}) {
  const fields = {goal};
  const text = String(target ?? '').trim();
  if (usesTarget(goal) && text !== '') fields.target = Number(text);
  if (usesMotions(goal)) fields.motions = !!motions;
  return fields;
}

/** The label of plan job `job` in the list of a scene's plans. */
export function planLabel(job) {
  const when = (job.created_at || '').slice(0, 19).replace('T', ' ');
  const goal = goalOf(job);
  const request = job.request || {};
  let what = goal;
  if (goal === 'graph') what += job.summary && job.summary.optimizations ? ` · ${job.summary.optimizations}` : '';
  if (goal === 'free') what += ` ${request.target ?? (job.result ? job.result.target : '?')}`;
  if (request.motions) what += ' with motions';
  if (job.result && job.result.found === false) what += ' · not found';
  if (job.state === 'truncated') what += ' · truncated';
  return `${when} · ${what}`;
}

/** The counters of a goal's answer, [key, label], as the page's counter table shows them. */
export const GOAL_COUNTERS = [
  ['attempts', 'checks'], ['evaluated', 'configurations evaluated'],
  ['stable_configurations', 'stable'], ['decided_by_statics', 'decided by statics'],
  ['undecided', 'undecided (not stable)'], ['wall_seconds', 'wall time, s'],
];

const plural = (n, one, many = `${one}s`) => `${n} ${n === 1 ? one : many}`;

/**
 * What the answer `result` of a goal plan says: {goal, found, headline, notes, items, steps,
 * marks}. `headline` is one sentence; `notes` are warnings (not found, truncated, undecided);
 * `items` [{text, kind}] list the answer body by body; `steps` are the bodies to step through
 * in removal order (null for removable); `marks` {body id: 'removable'|'undecided'|'target'}
 * colour bodies in 3D. `label(id)` names a body; `motions` says whether motions were asked.
 */
export function describeAnswer(result, {label = String, motions = false} = {}) {
  const counters = result.counters || {};
  const answer = result.goal === 'removable' ? describeRemovable(result, label)
      : result.goal === 'sequence' ? describeSequence(result, label, motions)
      : describeFree(result, label, motions);
  answer.goal = result.goal;
  if (counters.truncated) {
    answer.notes.push(`The search was truncated: ${counters.truncated_reason || 'no reason given'}. ` +
                      (answer.found === false ? 'A search cut short proves nothing: there may still be an answer.'
                                              : 'The answer may be incomplete.'));
  }
  return answer;
}

function describeRemovable(result, label) {
  const n = result.from.length;
  const out = result.removable;
  const undecided = result.verdicts.filter((v) => v.rest === 'undecided').map((v) => v.body);
  const headline = out.length === 0
      ? `None of the ${plural(n, 'body', 'bodies')} can come out now.`
      : `${out.length} of ${plural(n, 'body', 'bodies')} can come out now: ${out.join(', ')}`;
  const notes = [];
  if (result.from_verdict === 'unstable') {
    notes.push(`The configuration asked about (${result.from.join(', ')}) is not stable itself.`);
  } else if (result.from_verdict === 'undecided') {
    notes.push(`The check of the configuration asked about (${result.from.join(', ')}) could not decide.`);
  }
  if (undecided.length) {
    const one = undecided.length === 1;
    notes.push(`${one ? 'The rest without 1 body' : `The rests without ${undecided.length} bodies`} could ` +
               `not be decided, so ${one ? 'it is' : 'they are'} not counted as removable: ${undecided.join(', ')}.`);
  }
  const how = {
    stable: 'comes out: the rest stays stable',
    unstable: 'stays: without it the rest is not stable',
    undecided: 'undecided: the check of the rest could not decide',
  };
  const items = result.verdicts.map((v) => ({
    text: `${label(v.body)}: ${how[v.rest] || v.rest}`,
    kind: v.rest === 'stable' ? 'removable' : v.rest,
    body: v.body,
  }));
  const marks = {};
  for (const id of out) marks[id] = 'removable';
  for (const id of undecided) marks[id] = 'undecided';
  return {found: null, headline, notes, items, steps: null, marks};
}

const EACH_MOTION = ' with a motion for each removal';

/** The server's words for an answer not found ("reason"), as a sentence; '' when it gave none. */
function serverReason(result) {
  const r = (result.reason || '').trim();
  return r ? `${r[0].toUpperCase()}${r.slice(1)}${r.endsWith('.') ? '' : '.'}` : '';
}

function describeSequence(result, label, motions) {
  const withMotions = motions ? ', each with a motion' : '';
  if (!result.found) {
    return {
      found: false,
      headline: 'No sequence found.',
      notes: result.counters && result.counters.truncated ? [] : [
        serverReason(result) ||
        `No order of removals keeps every configuration on the way stable${motions ? EACH_MOTION : ''}.`],
      items: [], steps: [], marks: {},
    };
  }
  const seq = result.sequence;
  return {
    found: true,
    headline: `Found a sequence of ${plural(seq.length, 'removal')}${withMotions}: ${seq.join(' → ')}`,
    notes: [],
    items: seq.map((id) => ({text: label(id), kind: 'removal', body: id})),
    steps: [...seq],
    marks: {},
  };
}

function describeFree(result, label, motions) {
  const target = result.target;
  if (!result.found) {
    return {
      found: false,
      headline: `${label(target)} cannot be freed.`,
      notes: result.counters && result.counters.truncated ? [] : [
        serverReason(result) ||
        `No removals leave a stable configuration from which it comes out${motions ? EACH_MOTION : ''}.`],
      items: [], steps: [], marks: {[target]: 'target'},
    };
  }
  const removals = result.removals;
  const headline = removals.length
      ? `Free ${label(target)} by removing ${removals.map(label).join(', ')} first ` +
        `(${plural(removals.length, 'removal')}).`
      : `${label(target)} can come out right away.`;
  return {
    found: true,
    headline,
    notes: [],
    items: [...removals.map((id) => ({text: label(id), kind: 'removal', body: id})),
            {text: `${label(target)}: the target, free now`, kind: 'target', body: target}],
    // The target's own removal is the last step, as its motion is the last one.
    steps: [...removals, target],
    marks: {[target]: 'target'},
  };
}
