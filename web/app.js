// The viewer: scene list and upload, the 3D scene, plans with live progress (the whole graph or
// a goal's answer), the disassembly graph, sequences, queries and removal motions. Everything
// comes from the HTTP API; the page keeps its state in `state`, which it also exposes as
// window.dismantle for the browser tests.

import {api, ApiError, idFromLocation} from '/assets/api.js';
import {authState, wireTokenButton} from '/assets/auth.js';
import {SceneView} from '/assets/scene3d.js';
import {GraphView} from '/assets/graphview.js';
import * as masks from '/assets/masks.js';
import {matchMeshFiles, meshFileRefs, meshFormat, withMeshIds} from '/assets/meshfiles.js';
import {buildTimeline, Player} from '/assets/motion.js';
import {describeAnswer, GOAL_COUNTERS, goalFields, goalOf, hasAnswer, planLabel, usesMotions, usesTarget}
  from '/assets/goals.js';

/** Graphs larger than this are shown by their first levels only. */
const MAX_GRAPH_NODES = 5000;
const SEQUENCE_PAGE = 20;

const $ = (id) => document.getElementById(id);

const state = {
  viewerReady: false,  // the 3D view has drawn the current scene
  graphReady: false,   // the graph of the current plan is on screen
  plansReady: false,   // the scene's plans are listed and the newest is shown
  sceneId: null,
  scene: null,
  contacts: null,
  graphId: null,
  graph: null,
  graphShown: 0,       // nodes on screen
  selectedBody: null,
  selectedNode: null,
  sequence: null,      // body ids in removal order
  step: 0,             // bodies of `sequence` removed so far
  motion: null,        // {jobId, result, timeline}
  goal: null,          // the goal answer shown: {jobId, goal, result, answer}
  goalReady: false,    // that answer is on screen
  planJob: null,       // the plan running now
  planState: null,     // how the last plan started here ended
  progressEvents: 0,   // progress documents received for it
  errors: [],          // messages shown to the user
  uploadedMeshes: null,  // {file name: mesh id} of the last scene uploaded with its mesh files
};

const view3d = new SceneView($('view3d'), {onPick: (id) => selectBody(id)});
const graphView = new GraphView($('graph'), {onSelect: (node) => selectNode(node.id)});
const player = new Player(renderMotionFrame);
window.dismantle = {state, view3d, graphView, player, auth: authState};

// --- helpers ---------------------------------------------------------------------------------

function setStatus(text) {
  $('status').textContent = text;
}

function escapeHtml(s) {
  return String(s).replace(/[&<>"']/g, (c) => `&#${c.charCodeAt(0)};`);
}

/** Shows an error; invalid input lists each field by its JSON pointer. */
function showError(error, context) {
  const e = error instanceof ApiError ? error : new ApiError(0, {title: 'Error', detail: String(error)});
  $('errors-title').textContent = `${context}: ${e.title}${e.status ? ` (${e.status})` : ''}`;
  $('errors-detail').textContent = e.detail;
  $('errors-list').innerHTML = e.errors
      .map((x) => `<li><code>${escapeHtml(x.pointer || '')}</code> ${escapeHtml(x.detail || x.message || '')}</li>`)
      .join('');
  $('errors').hidden = false;
  state.errors.push({context, status: e.status, title: e.title, detail: e.detail, errors: e.errors});
}

function clearError() {
  $('errors').hidden = true;
}

function bodyLabel(id) {
  const body = state.scene && state.scene.bodies.find((b) => b.id === id);
  return body && body.name ? `${id} (${body.name})` : `${id}`;
}

function fixedIds() {
  return state.scene ? state.scene.bodies.filter((b) => b.fixed).map((b) => b.id) : [];
}

function movableCount() {
  return state.scene ? state.scene.bodies.filter((b) => !b.fixed).length : 0;
}

/** Mask of the configuration left after removing `removed` from the graph's root. */
function maskAfter(removed) {
  return masks.maskAfter(state.graph.root, state.graph.bodies, removed);
}

function fmt(x, digits = 3) {
  return Number(x).toPrecision(digits);
}

// --- scenes ----------------------------------------------------------------------------------

async function refreshScenes(selectId) {
  const scenes = await api.getAll('/v1/scenes', {pageSize: 200});
  const select = $('scene-select');
  select.innerHTML = scenes
      .map((s) => `<option value="${s.id}">${escapeHtml(s.name || s.id)} · ${s.bodies} bodies</option>`)
      .join('');
  const wanted = selectId || new URLSearchParams(location.hash.slice(1)).get('scene');
  const id = scenes.some((s) => s.id === wanted) ? wanted : scenes.length ? scenes[0].id : null;
  if (id) {
    select.value = id;
    await selectScene(id);
  } else {
    $('scene-name').textContent = 'No scene';
    $('scene-meta').textContent = '';
    setStatus('no scenes yet: upload one');
  }
  $('scene-delete').disabled = !id;
}

async function selectScene(id) {
  player.pause();
  state.viewerReady = false;
  state.plansReady = false;
  state.sceneId = id;
  history.replaceState(null, '', `#scene=${id}`);
  setStatus('loading scene…');
  const scene = await api.get(`/v1/scenes/${id}`);
  if (state.sceneId !== id) return;
  state.scene = scene;
  state.contacts = null;
  $('plan-target').value = '';
  selectBody(null);
  resetGraph();
  await view3d.load(scene);
  view3d.renderNow();
  state.viewerReady = true;
  await showSceneMeta();
  $('extract-body').innerHTML = scene.bodies.filter((b) => !b.fixed)
      .map((b) => `<option value="${b.id}">${escapeHtml(bodyLabel(b.id))}</option>`).join('');
  setStatus('');
  api.get(`/v1/scenes/${id}/contacts`).then((c) => {
    if (state.sceneId !== id) return;
    state.contacts = c;
    if (state.selectedBody !== null) selectBody(state.selectedBody);
  }).catch((e) => showError(e, 'Contacts'));
  await refreshPlans(true);
}

/**
 * Stores what the user gave (picked or dropped): one scene JSON, with the OBJ/STL files that its
 * meshes name by "file". Each such file is uploaded (POST /v1/meshes) and its name replaced by
 * the mesh id before the scene is posted. Files the scene names but that were not given are
 * listed by pointer and nothing is stored.
 */
async function uploadFiles(fileList) {
  const files = [...fileList];
  clearError();
  const scenes = files.filter((f) => !meshFormat(f.name));
  if (scenes.length !== 1) {
    const detail = scenes.length === 0
        ? 'give a scene JSON together with the mesh files it names'
        : `give one scene JSON at a time, not ${scenes.length} (${scenes.map((f) => f.name).join(', ')})`;
    showError(new ApiError(0, {title: 'Nothing uploaded', detail}), 'Upload');
    return;
  }
  const sceneFile = scenes[0];
  const text = await sceneFile.text();
  let scene = null;
  try {
    scene = JSON.parse(text);
  } catch {
    // Not JSON: the server says where it breaks.
  }
  const refs = meshFileRefs(scene);
  if (refs.length === 0) return uploadScene(text, sceneFile.name);

  const {files: meshFiles, missing, unused} = matchMeshFiles(refs, files.filter((f) => f !== sceneFile));
  if (missing.length > 0) {
    const names = [...new Set(refs.filter((r) => !meshFiles.has(r.name)).map((r) => r.name))];
    showError(new ApiError(0, {
      title: 'Mesh files missing',
      detail: `${sceneFile.name} names ${names.length} mesh file${names.length > 1 ? 's' : ''} ` +
              `that ${names.length > 1 ? 'were' : 'was'} not given with it: ${names.join(', ')}. ` +
              'Pick or drop the scene together with its OBJ/STL files; nothing was stored.',
      errors: missing,
    }), `Upload of ${sceneFile.name}`);
    return;
  }
  const ids = new Map();
  let k = 0;
  for (const [name, file] of meshFiles) {
    setStatus(`uploading mesh ${++k} of ${meshFiles.size}: ${name}…`);
    try {
      const {data} = await api.postBytes(`/v1/meshes?format=${meshFormat(name)}`, await file.arrayBuffer());
      ids.set(name, data.id);
    } catch (e) {
      setStatus('');
      showError(e, `Upload of ${name} (no scene stored)`);
      return;
    }
  }
  state.uploadedMeshes = Object.fromEntries(ids);
  const note = unused.length ? ` (not named by the scene: ${unused.join(', ')})` : '';
  await uploadScene(JSON.stringify(withMeshIds(scene, ids)), `${sceneFile.name} with ${ids.size} meshes${note}`);
}

async function uploadScene(text, filename) {
  clearError();
  setStatus(`uploading ${filename}…`);
  try {
    const {headers} = await api.post('/v1/scenes', text);
    const id = idFromLocation(headers);
    setStatus(`stored ${filename}`);
    await refreshScenes(id);
  } catch (e) {
    setStatus('');
    showError(e, `Upload of ${filename}`);
  }
}

async function deleteScene() {
  const id = state.sceneId;
  if (!id || !confirm(`Delete the scene "${state.scene.name || id}" with its plans and motions?`)) return;
  try {
    await api.del(`/v1/scenes/${id}`);
    state.sceneId = null;
    history.replaceState(null, '', '#');
    view3d.clear();
    resetGraph();
    await refreshScenes();
    setStatus('scene deleted');
  } catch (e) {
    showError(e, 'Delete');
  }
}

/** Stores the selected disassembly sequence, reversed, as an assembly demonstration. */
async function saveDemonstration() {
  if (!state.sequence) return;
  const order = [...state.sequence].reverse();
  try {
    await api.post(`/v1/scenes/${state.sceneId}/demonstrations`, {order});
    $('demo-text').textContent = `stored: ${order.join(' → ')}; the next plan uses it`;
    await showSceneMeta();
  } catch (e) {
    showError(e, 'Demonstration');
  }
}

/** Name and counts of the scene; demonstrations are those in the scene plus those posted. */
async function showSceneMeta() {
  const scene = state.scene;
  const movable = scene.bodies.filter((b) => !b.fixed).length;
  const posted = (await api.get(`/v1/scenes/${scene.id}/demonstrations`)).items.length;
  if (state.scene !== scene) return;
  const demos = scene.demonstrations.length + posted;
  $('scene-name').textContent = scene.name || scene.id;
  $('scene-meta').textContent = `${scene.bodies.length} bodies (${movable} movable), ` +
      `${demos} demonstration${demos === 1 ? '' : 's'}`;
}

// --- bodies ----------------------------------------------------------------------------------

function selectBody(id) {
  state.selectedBody = id;
  view3d.select(id);
  const body = id === null || !state.scene ? null : state.scene.bodies.find((b) => b.id === id);
  $('body-info').hidden = !body;
  if (!body) {
    view3d.showMarkers([]);
    return;
  }
  // The plan form's target follows the body picked last.
  if (!body.fixed) $('plan-target').value = body.id;
  $('body-id').textContent = body.id;
  $('body-name').textContent = body.name || '—';
  $('body-mass').textContent = body.fixed ? 'fixed to the world' : `${fmt(body.mass_properties.mass)} kg`;
  const shape = body.shape;
  $('body-shape').textContent = shape.type === 'box' ? `box ${shape.size.map((v) => fmt(v)).join(' × ')} m`
      : shape.type === 'sphere' ? `sphere r ${fmt(shape.radius)} m`
      : shape.type === 'cylinder' ? `cylinder r ${fmt(shape.radius)} m, length ${fmt(shape.length)} m`
      : shape.type === 'compound' ? `compound of ${shape.parts.length}` : 'mesh';
  if (!state.contacts) {
    $('body-contacts').textContent = 'computing…';
    return;
  }
  const pairs = state.contacts.pairs.filter((p) => p.a === id || p.b === id);
  const others = pairs.map((p) => (p.a === id ? p.b : p.a));
  const ground = state.contacts.on_ground.includes(id);
  $('body-contacts').textContent = [...(ground ? ['ground'] : []), ...others.map(bodyLabel)].join(', ') || 'none';
  view3d.showMarkers(pairs.map((p) => p.point));
}

// --- plans -----------------------------------------------------------------------------------

function resetGraph() {
  player.pause();
  graphView.destroy();
  state.graphId = null;
  state.graph = null;
  state.graphReady = false;
  state.graphShown = 0;
  state.selectedNode = null;
  state.sequence = null;
  state.step = 0;
  state.motion = null;
  state.goal = null;
  state.goalReady = false;
  $('goal').hidden = true;
  $('goal-list').innerHTML = '';
  $('goal-notes').innerHTML = '';
  $('graph-note').hidden = true;
  // The whole assembly, unmarked, until the next plan says otherwise.
  view3d.setMarks({});
  view3d.showConfiguration([...view3d.bodies.keys()]);
  view3d.resetPoses();
  $('counters').innerHTML = '';
  $('plan-text').textContent = '';
  $('plan-undecided').hidden = true;
  $('plan-progress').value = 0;
  $('node-info').hidden = true;
  $('sequence-list').innerHTML = '';
  $('sequence-total').textContent = '';
  $('graph-text').textContent = '';
  $('query-text').textContent = '';
  $('motion-steps').innerHTML = '';
  $('motion-marks').innerHTML = '';
  $('motion-text').textContent = '';
  $('motion-time').textContent = '';
  $('demo-text').textContent = '';
  $('step-text').textContent = '';
  for (const b of ['extract', 'save-demo', 'motion-plan', 'motion-play', 'motion-scrub', 'step-back', 'step-forward',
                   'seq-prev-page', 'seq-next-page']) {
    $(b).disabled = true;
  }
}

/** Lists the scene's earlier plans; with `loadNewest`, shows the newest finished one. */
async function refreshPlans(loadNewest) {
  const id = state.sceneId;
  const jobs = (await api.get(`/v1/jobs?scene=${id}&page_size=100`)).items.filter((j) => j.kind === 'plan');
  if (state.sceneId !== id) return;
  const finished = jobs.filter(hasAnswer);
  $('plan-select').innerHTML = finished.length
      ? finished.map((j) => `<option value="${j.id}">${escapeHtml(planLabel(j))}</option>`).join('')
      : '<option value="">no plans yet</option>';
  if (loadNewest && finished.length) await showPlan(finished[0]);
  if (state.sceneId === id) state.plansReady = true;
}

async function startPlan() {
  clearError();
  const optimizations = [...document.querySelectorAll('#optimizations input[type=checkbox]:checked')]
      .map((c) => c.value);
  const goal = goalFields({goal: $('plan-goal').value, target: $('plan-target').value,
                           motions: $('plan-motions').checked});
  const body = {...goal, optimizations, threads: Number($('threads').value) || 1};
  try {
    const {headers} = await api.post(`/v1/scenes/${state.sceneId}/plans`, body);
    const jobId = idFromLocation(headers);
    resetGraph();
    state.planJob = jobId;
    state.planState = 'queued';
    state.progressEvents = 0;
    $('plan-cancel').disabled = false;
    $('plan-start').disabled = true;
    $('plan-text').textContent = 'queued…';
    const job = await watchJob(jobId, showPlanProgress);
    state.planJob = null;
    state.planState = job.state;
    $('plan-cancel').disabled = true;
    $('plan-start').disabled = false;
    if (job.state === 'succeeded' || job.state === 'truncated') {
      await refreshPlans(false);
      await showPlan(job);
    } else {
      $('plan-text').textContent = `plan ${job.state}${job.error ? `: ${job.error.detail || job.error.title}` : ''}`;
    }
  } catch (e) {
    state.planJob = null;
    $('plan-cancel').disabled = true;
    $('plan-start').disabled = false;
    showError(e, 'Plan');
  }
}

function showPlanProgress(p) {
  if (!p) return;
  state.progressEvents++;
  $('plan-progress').value = p.levels ? Math.min(p.level / p.levels, 1) : 0;
  $('plan-text').textContent = `level ${p.level} of ${p.levels} · ${p.evaluated} configurations evaluated · ` +
      `${p.stable} stable · ${p.attempts} simulations · ${fmt(p.elapsed_s, 2)} s`;
}

/**
 * Follows a job until it ends: its server-sent events (read with fetch, so that they carry the
 * API token), or polling when the stream breaks or the server has no stream to spare.
 * `onProgress` gets each progress document. Resolves with the final job.
 */
function watchJob(jobId, onProgress) {
  return new Promise((resolve, reject) => {
    let done = false;
    const finish = async () => {
      if (done) return;
      done = true;
      try {
        resolve(await api.get(`/v1/jobs/${jobId}`));
      } catch (e) {
        reject(e);
      }
    };
    const poll = async () => {
      while (!done) {
        const job = await api.get(`/v1/jobs/${jobId}`);
        onProgress(job.progress);
        if (['succeeded', 'failed', 'cancelled', 'truncated'].includes(job.state)) return finish();
        await new Promise((r) => setTimeout(r, 400));
      }
    };
    const events = api.events(`/v1/jobs/${jobId}/events`, (e) => {
      if (done) return;
      if (e.type === 'progress') onProgress(JSON.parse(e.data));
      else if (e.type === 'state') onProgress(JSON.parse(e.data).progress);
      else if (e.type === 'done') {
        events.close();
        finish();
      }
    });
    events.ended.then(() => {
      // Ended without "done": follow the job by polling.
      if (!done) poll().catch(reject);
    }, (e) => {
      if (done) return;
      events.close();
      // No token given: polling would only ask again.
      if (e instanceof ApiError && e.status === 401) {
        done = true;
        reject(e);
      } else {
        poll().catch(reject);
      }
    });
  });
}

async function cancelPlan() {
  if (!state.planJob) return;
  try {
    await api.post(`/v1/jobs/${state.planJob}:cancel`);
    $('plan-text').textContent = 'cancelling…';
  } catch (e) {
    showError(e, 'Cancel');
  }
}

const COUNTERS = [
  ['stable_configurations', 'stable configurations'], ['sequences', 'sequences'],
  ['attempts', 'simulations started'], ['fully_simulated', 'fully simulated'],
  ['decided_by_A', 'decided by A'], ['decided_by_B', 'decided by B'], ['decided_by_C', 'decided by C'],
  ['decided_by_statics', 'decided by statics'],
  ['evaluated', 'configurations evaluated'], ['undecided', 'undecided (not stable)'],
  ['wall_seconds', 'wall time, s'],
];

/** The counter table: `rows` [key, label] of the object `values`. */
function showCounters(rows, values) {
  $('counters').innerHTML = rows.map(([k, label]) =>
      `<tr${k === 'undecided' && values[k] > 0 ? ' class="warn"' : ''}><td>${label}</td><td data-counter="${k}">` +
      `${k === 'wall_seconds' ? fmt(values[k], 3) : escapeHtml(values[k] ?? '–')}</td></tr>`).join('');
}

/** Checks that could not decide are not stable configurations: says so, with their masks. */
function showUndecided(counters, consequence) {
  const n = counters.undecided || 0;
  const masks = counters.undecided_configurations || [];
  $('plan-undecided').hidden = !(n > 0);
  $('plan-undecided').textContent = n > 0
      ? `${n} configuration${n > 1 ? 's' : ''} could not be decided (the simulation ` +
        `failed or ran out of budget) and ${n > 1 ? 'are' : 'is'} ${consequence}: ` +
        masks.join(' ') + (n > masks.length ? ' …' : '')
      : '';
}

/** Shows finished plan job `job`: its graph, or the answer of its goal. */
async function showPlan(job) {
  resetGraph();
  if (goalOf(job) !== 'graph') return showGoal(job);
  const graphId = job.graph;
  state.graphId = graphId;
  const graph = await api.get(`/v1/graphs/${graphId}`);
  if (state.graphId !== graphId) return;
  state.graph = graph;
  const s = graph.summary;
  $('plan-progress').value = 1;
  $('plan-text').textContent = `${s.optimizations || 'no optimizations'}` +
      (s.truncated ? ` · truncated: ${s.truncated_reason}` : '') +
      ` · clusters ${s.clusters.map((c) => `{${c.join(' ')}}`).join(' ')}`;
  showCounters(COUNTERS, s);
  showUndecided(s, 'left out of the graph');
  $('plan-select').value = job.id;
  if (graph.nodes === 0) {
    // Not even the whole assembly is stable (or decided): no graph, sequences or motions.
    $('graph-text').textContent = 'no stable configuration: nothing to draw';
    $('sequence-total').textContent = '(0)';
    state.graphReady = true;
    return;
  }

  const limit = Math.min(graph.nodes, MAX_GRAPH_NODES);
  $('graph-text').textContent = `loading ${limit} of ${graph.nodes} configurations…`;
  const nodes = await api.getAll(`/v1/graphs/${graphId}/nodes`, {
    limit,
    onPage: (_, n) => ($('graph-text').textContent = `loading ${n} of ${limit}…`),
  });
  if (state.graphId !== graphId) return;
  nodes.length = Math.min(nodes.length, limit);
  if (nodes.length < graph.nodes) {
    // Cut at whole levels: a level drawn in part would look like the whole of it.
    const last = nodes[nodes.length - 1].level;
    const whole = nodes.filter((n) => n.level < last);
    if (whole.length) nodes.length = whole.length;
  }
  const complete = await graphView.show(nodes);
  if (!complete || state.graphId !== graphId) return;
  state.graphShown = nodes.length;
  const lastLevel = nodes.length ? nodes[nodes.length - 1].level : 0;
  $('graph-text').textContent = (nodes.length < graph.nodes
      ? `${nodes.length} of ${graph.nodes} configurations (levels 0–${lastLevel}); the rest is in the API`
      : `${graph.nodes} configurations, ${graphView.edgeCount} removals`) +
      (graphView.allEdges ? '' : '; edges drawn for the path and the selected node');
  state.graphReady = true;
  $('extract').disabled = false;
  $('motion-plan').disabled = false;
  await loadSequences('');
  await loadNewestMotion();
}

// --- goal answers ----------------------------------------------------------------------------

/**
 * Shows the answer of a goal plan (sequence, free, removable): the sentence and the list in the
 * Answer section, the marked bodies in 3D, the removals to step through and, when the plan
 * asked for them, the motions to play. Such a plan makes no graph, and the graph pane says so.
 */
function showGoal(job) {
  const result = job.result;
  const request = job.request || {};
  const answer = describeAnswer(result, {label: bodyLabel, motions: !!request.motions});
  state.goal = {jobId: job.id, goal: result.goal, result, answer};
  const counters = result.counters || {};
  $('plan-select').value = job.id;
  $('plan-progress').value = 1;
  $('plan-text').textContent = `${result.goal} plan · ` +
      `${(request.optimizations || []).join('') || 'no optimizations'}` +
      (counters.truncated ? ` · truncated: ${counters.truncated_reason}` : '');
  showCounters(GOAL_COUNTERS, counters);
  showUndecided(counters, 'counted as not stable');
  $('graph-text').textContent = `no graph: a ${result.goal} plan`;
  $('graph-note').textContent = `A “${result.goal}” plan answers one question and makes no graph: ` +
      'its answer is under Answer, on the left.';
  $('graph-note').hidden = false;

  $('goal').hidden = false;
  $('goal-name').textContent = `(${result.goal})`;
  $('goal-text').textContent = answer.headline;
  $('goal-text').classList.toggle('warn', answer.found === false);
  $('goal-notes').innerHTML = answer.notes.map((n) => `<p class="warn">${escapeHtml(n)}</p>`).join('');
  const list = $('goal-list');
  list.className = answer.steps ? 'steps' : 'verdicts';
  list.innerHTML = answer.items.map((item) =>
      `<li class="${escapeHtml(item.kind)}" data-body="${item.body}">${escapeHtml(item.text)}</li>`).join('');
  if (answer.steps) {
    // Clicking a removal shows the configuration right after it.
    list.querySelectorAll('li').forEach((li, i) => li.addEventListener('click', () => showStep(i + 1)));
  }

  view3d.setMarks(answer.marks);
  if (result.goal === 'removable') {
    // The configuration asked about; bodies outside it are ghosts.
    view3d.showConfiguration([...result.from, ...fixedIds()], 'ghost');
  }
  if (result.motions) showMotion(job.id, result.motions);
  if (answer.steps && answer.steps.length) {
    state.sequence = answer.steps;
    showStep(0);
  }
  state.goalReady = true;
}

// --- graph nodes -----------------------------------------------------------------------------

async function selectNode(mask) {
  if (!state.graph) return;
  player.pause();
  const graphId = state.graphId;
  const node = await api.get(`/v1/graphs/${graphId}/nodes/${mask}`);
  if (state.graphId !== graphId) return;
  state.selectedNode = mask;
  view3d.resetPoses();
  view3d.showConfiguration([...node.bodies, ...fixedIds()], 'ghost');
  graphView.setCurrent(mask);
  const removed = state.graph.bodies.filter((id) => !node.bodies.includes(id));
  $('node-info').hidden = false;
  $('node-mask').textContent = mask;
  $('node-text').innerHTML =
      `Level ${node.level}: ${node.bodies.length} bodies (${escapeHtml(node.bodies.join(', '))}), ` +
      `decided by <b>${escapeHtml(node.decided_by)}</b>.` +
      (removed.length ? ` Removed: ${escapeHtml(removed.join(', '))}.` : '') +
      ` ${escapeHtml(node.sequences)} sequence${node.sequences === '1' ? '' : 's'} from here; ` +
      `${node.children.length} removable next${node.children.length ? ` (${escapeHtml(node.children.map((c) => c.removed).join(', '))})` : ''}.`;
}

// --- sequences -------------------------------------------------------------------------------

const sequencePages = {tokens: [''], index: 0};

async function loadSequences(token) {
  const graphId = state.graphId;
  const page = await api.get(`/v1/graphs/${graphId}/sequences?page_size=${SEQUENCE_PAGE}` +
                             (token ? `&page_token=${encodeURIComponent(token)}` : ''));
  if (state.graphId !== graphId) return;
  if (!token) sequencePages.tokens = [''], sequencePages.index = 0;
  const first = sequencePages.index * SEQUENCE_PAGE;
  $('sequence-total').textContent = `(${page.total})`;
  $('sequence-list').start = first + 1;
  $('sequence-list').innerHTML = page.items
      .map((seq, i) => `<li data-index="${i}">${escapeHtml(seq.join(' → '))}</li>`).join('');
  $('sequence-list').querySelectorAll('li').forEach((li, i) =>
      li.addEventListener('click', () => setSequence(page.items[i], li)));
  sequencePages.next = page.next_page_token || '';
  $('seq-next-page').disabled = !sequencePages.next;
  $('seq-prev-page').disabled = sequencePages.index === 0;
  if (!state.sequence && page.items.length) setSequence(page.items[0], $('sequence-list').firstElementChild);
}

function setSequence(sequence, li) {
  document.querySelectorAll('#sequence-list li.active').forEach((x) => x.classList.remove('active'));
  if (li) li.classList.add('active');
  state.sequence = sequence;
  const masks = [state.graph.root];
  for (let k = 1; k <= sequence.length; k++) masks.push(maskAfter(sequence.slice(0, k)));
  graphView.highlightPath(masks);
  showStep(0);
}

/** Shows the configuration after the first `k` removals of the current sequence. */
function showStep(k) {
  const seq = state.sequence;
  if (!seq) return;
  player.pause();
  state.step = Math.max(0, Math.min(k, seq.length));
  const removed = seq.slice(0, state.step);
  view3d.resetPoses();
  const present = state.scene.bodies.map((b) => b.id).filter((id) => !removed.includes(id));
  view3d.showConfiguration(present, 'ghost');
  if (state.graph) {
    const mask = maskAfter(removed);
    graphView.setCurrent(mask);
    state.selectedNode = mask;
  }
  const last = seq[state.step - 1];
  const isTarget = state.goal && state.goal.goal === 'free' && last === state.goal.result.target;
  $('step-text').textContent = state.step === 0 ? `start of ${seq.length} removals`
      : `removed ${state.step} of ${seq.length}: ${bodyLabel(last)}${isTarget ? ', the target' : ''}`;
  document.querySelectorAll('#goal-list.steps li')
      .forEach((li, i) => li.classList.toggle('active', i === state.step - 1));
  $('step-back').disabled = state.step === 0;
  $('save-demo').disabled = seq.length !== (state.graph ? state.graph.bodies.length : movableCount());
  $('step-forward').disabled = state.step === seq.length;
}

async function extractQuery() {
  const body = Number($('extract-body').value);
  try {
    const {data} = await api.post(`/v1/graphs/${state.graphId}/queries`, {type: 'extract', body});
    if (!data.found) {
      $('query-text').textContent = `${bodyLabel(body)} cannot be freed in this graph.`;
      graphView.highlightPath([]);
      return;
    }
    graphView.highlightPath(data.path);
    $('query-text').textContent = data.removals.length
        ? `Free ${bodyLabel(body)} by removing ${data.removals.map(bodyLabel).join(', ')} first ` +
          `(${data.removals.length} removal${data.removals.length === 1 ? '' : 's'}).`
        : `${bodyLabel(body)} can be removed right away.`;
    state.sequence = data.removals;
    document.querySelectorAll('#sequence-list li.active').forEach((x) => x.classList.remove('active'));
    showStep(data.removals.length);
  } catch (e) {
    showError(e, 'Query');
  }
}

// --- motions ---------------------------------------------------------------------------------

async function planMotions() {
  clearError();
  const body = state.sequence && state.sequence.length === state.graph.bodies.length
      ? {sequence: state.sequence} : {};
  $('motion-plan').disabled = true;
  $('motion-text').textContent = 'planning…';
  try {
    const {headers} = await api.post(`/v1/graphs/${state.graphId}/motions`, body);
    const job = await watchJob(idFromLocation(headers), () => {});
    if (job.state !== 'succeeded') {
      $('motion-text').textContent = `motion plan ${job.state}${job.error ? `: ${job.error.detail}` : ''}`;
      return;
    }
    showMotion(job.id, job.result);
  } catch (e) {
    showError(e, 'Motion plan');
  } finally {
    $('motion-plan').disabled = !state.graph;
  }
}

async function loadNewestMotion() {
  const graphId = state.graphId;
  const list = await api.get(`/v1/graphs/${graphId}/motions?page_size=100`);
  if (state.graphId !== graphId) return;
  const done = list.items.find((j) => j.state === 'succeeded' && j.result);
  if (done) showMotion(done.id, done.result);
}

function describeStep(step) {
  const who = bodyLabel(step.body);
  if (!step.found) {
    const by = [...(step.blocked_by || []).map(bodyLabel), ...(step.blocked_by_ground ? ['ground'] : [])];
    return `${who}: no removal found: ${step.reason}${by.length ? ` (blocked by ${by.join(', ')})` : ''}`;
  }
  const how = step.method === 'straight'
      ? `straight along [${step.direction.map((v) => fmt(v, 2)).join(', ')}]` : `${step.method} path`;
  return `${who}: ${how}, ${fmt(step.length, 2)} m`;
}

/** Loads motion plan `result` (a motion job's result, or a goal's motions) into the player. */
function showMotion(jobId, result) {
  const timeline = buildTimeline(result, view3d.radius || 0.1);
  state.motion = {jobId, result, timeline};
  $('motion-text').textContent = `${result.steps.length} steps, ` +
      `${result.steps.filter((s) => !s.found).length} failed · planned in ${fmt(result.planning_time_s, 2)} s`;
  $('motion-steps').innerHTML = result.steps.map((s, i) =>
      `<li data-index="${i}" class="${s.found ? '' : 'failed'}">${escapeHtml(describeStep(s))}</li>`).join('');
  $('motion-steps').querySelectorAll('li').forEach((li, i) =>
      li.addEventListener('click', () => player.seek(timeline.steps[i].start + 1e-6)));
  const total = timeline.duration || 1;
  let marks = '';
  let t = 0;
  for (const s of timeline.steps) {
    if (s.start > t) marks += `<span class="gap" style="flex:${s.start - t}"></span>`;
    marks += `<span class="${s.step.found ? s.step.method : 'failed'}" style="flex:${s.duration}" title="${escapeHtml(describeStep(s.step))}"></span>`;
    t = s.start + s.duration;
  }
  $('motion-marks').innerHTML = marks;
  $('motion-play').disabled = false;
  $('motion-scrub').disabled = false;
  $('motion-scrub').dataset.total = total;
  // The motion starts from the full assembly.
  view3d.resetPoses();
  view3d.showConfiguration(state.scene.bodies.map((b) => b.id), 'ghost');
  player.speed = Number($('motion-speed').value);
  player.load(timeline);
}

function renderMotionFrame(frame, t) {
  const timeline = state.motion && state.motion.timeline;
  if (!timeline) return;
  for (const [id, b] of Object.entries(frame.bodies)) {
    const bodyId = Number(id);
    const entry = view3d.bodies.get(bodyId);
    if (!entry) continue;
    if (b.state === 'gone') {
      view3d.setBodyState(bodyId, 'hidden');
      continue;
    }
    view3d.setBodyState(bodyId, 'normal');
    entry.material.color.setHex(b.state === 'failed' ? 0xd62728 : view3d.colorOf(bodyId));
    if (b.state === 'moving') view3d.setBodyPose(bodyId, b.position, b.orientation, b.opacity);
    else view3d.setBodyPose(bodyId, entry.home.position, entry.home.orientation, 1);
  }
  view3d.requestRender();
  const total = timeline.duration || 1;
  $('motion-scrub').value = Math.round((t / total) * 1000);
  $('motion-time').textContent = `${t.toFixed(2)} / ${total.toFixed(2)} s` +
      (frame.index >= 0 ? ` · step ${frame.index + 1} of ${timeline.steps.length}` : '');
  $('motion-play').textContent = player.playing ? 'Pause' : 'Play';
  document.querySelectorAll('#motion-steps li').forEach((li, i) => li.classList.toggle('active', i === frame.index));
  state.motionTime = t;
  state.motionStep = frame.index;
  state.motionPlaying = player.playing;
}

// --- wiring ----------------------------------------------------------------------------------

/** The target is for "free" only, motions for "sequence" and "free"; a picked body fills the target. */
function updateGoalForm() {
  const goal = $('plan-goal').value;
  $('plan-target').disabled = !usesTarget(goal);
  $('plan-motions').disabled = !usesMotions(goal);
  const picked = state.scene && state.scene.bodies.find((b) => b.id === state.selectedBody);
  if (usesTarget(goal) && $('plan-target').value === '' && picked && !picked.fixed) {
    $('plan-target').value = picked.id;
  }
}

function wire() {
  $('scene-select').addEventListener('change', (e) => selectScene(e.target.value).catch((x) => showError(x, 'Scene')));
  $('upload').addEventListener('change', async (e) => {
    if (e.target.files.length) await uploadFiles(e.target.files);
    e.target.value = '';
  });
  let dragDepth = 0;
  document.addEventListener('dragenter', (e) => {
    e.preventDefault();
    dragDepth++;
    $('drop-overlay').hidden = false;
  });
  document.addEventListener('dragleave', () => {
    if (--dragDepth <= 0) $('drop-overlay').hidden = true, (dragDepth = 0);
  });
  document.addEventListener('dragover', (e) => e.preventDefault());
  document.addEventListener('drop', async (e) => {
    e.preventDefault();
    dragDepth = 0;
    $('drop-overlay').hidden = true;
    if (e.dataTransfer.files.length) await uploadFiles(e.dataTransfer.files);
  });
  $('errors-close').addEventListener('click', clearError);
  // A token entered from the header: load what could not be loaded without it.
  wireTokenButton({onEntered: () => {
    if (!state.scene) refreshScenes().catch((e) => showError(e, 'Scenes'));
  }});
  $('scene-delete').addEventListener('click', deleteScene);
  $('save-demo').addEventListener('click', saveDemonstration);
  $('plan-start').addEventListener('click', startPlan);
  $('plan-goal').addEventListener('change', updateGoalForm);
  $('plan-cancel').addEventListener('click', cancelPlan);
  $('plan-select').addEventListener('change', async (e) => {
    if (!e.target.value) return;
    try {
      await showPlan(await api.get(`/v1/jobs/${e.target.value}`));
    } catch (x) {
      showError(x, 'Plan');
    }
  });
  $('seq-next-page').addEventListener('click', () => {
    sequencePages.tokens[++sequencePages.index] = sequencePages.next;
    loadSequences(sequencePages.next).catch((x) => showError(x, 'Sequences'));
  });
  $('seq-prev-page').addEventListener('click', () => {
    const token = sequencePages.tokens[--sequencePages.index];
    loadSequences(token).catch((x) => showError(x, 'Sequences'));
  });
  $('step-back').addEventListener('click', () => showStep(state.step - 1));
  $('step-forward').addEventListener('click', () => showStep(state.step + 1));
  $('extract').addEventListener('click', extractQuery);
  $('motion-plan').addEventListener('click', planMotions);
  $('motion-play').addEventListener('click', () => (player.playing ? player.pause() : player.play()));
  $('motion-scrub').addEventListener('input', (e) => {
    // Read the slider first: pausing redraws the frame, which moves the slider to the old time.
    const t = (Number(e.target.value) / 1000) * (state.motion ? state.motion.timeline.duration : 0);
    player.pause();
    player.seek(t);
  });
  $('motion-speed').addEventListener('change', (e) => (player.speed = Number(e.target.value)));
  document.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'INPUT' || e.target.tagName === 'SELECT') return;
    if (e.key === 'ArrowRight' && state.sequence) showStep(state.step + 1);
    if (e.key === 'ArrowLeft' && state.sequence) showStep(state.step - 1);
    if (e.key === ' ' && state.motion) {
      e.preventDefault();
      player.playing ? player.pause() : player.play();
    }
  });
}

wire();
updateGoalForm();
refreshScenes().catch((e) => showError(e, 'Scenes'));
