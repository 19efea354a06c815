// Playback of a motion plan (the result of a motion job): one timeline over the removal steps,
// each body following its path, then carried on along its last direction while it fades out
// (that tail is only a visual cue: the plan ends where the body is clear). Failed steps are shown
// in red for a moment and then the body disappears, as if removed destructively.

export const EXIT_SECONDS = 0.8;
export const FAIL_SECONDS = 1.0;
export const PAUSE_SECONDS = 0.15;

function lerp(a, b, s) {
  return a.map((v, i) => v + (b[i] - v) * s);
}

/** Spherical interpolation of unit quaternions [w, x, y, z]. */
export function slerp(a, b, s) {
  let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
  let bb = b;
  if (dot < 0) {
    dot = -dot;
    bb = b.map((v) => -v);
  }
  if (dot > 0.9995) {
    const q = lerp(a, bb, s);
    const n = Math.hypot(...q);
    return q.map((v) => v / n);
  }
  const theta = Math.acos(dot);
  const wa = Math.sin((1 - s) * theta) / Math.sin(theta), wb = Math.sin(s * theta) / Math.sin(theta);
  return a.map((v, i) => v * wa + bb[i] * wb);
}

/** The timeline of `result` (a motion job's result): steps with start and duration, seconds. */
export function buildTimeline(result, sceneRadius) {
  const steps = [];
  let t = 0;
  for (const step of result.steps) {
    const path = step.found ? step.path : [];
    const travel = path.length ? path[path.length - 1].t : 0;
    let exitDir = [0, 0, 1];
    if (path.length >= 2) {
      const a = path[path.length - 2].position, b = path[path.length - 1].position;
      const d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
      const n = Math.hypot(...d);
      if (n > 1e-12) exitDir = d.map((v) => v / n);
    }
    const duration = step.found ? travel + EXIT_SECONDS : FAIL_SECONDS;
    steps.push({step, start: t, travel, duration, exitDir, exitLength: sceneRadius});
    t += duration + PAUSE_SECONDS;
  }
  const last = steps[steps.length - 1];
  return {steps, duration: last ? last.start + last.duration : 0};
}

/** Position and orientation on `path` at time `tau` (seconds from the step's start). */
export function poseOnPath(path, tau) {
  if (tau <= path[0].t) return {position: path[0].position, orientation: path[0].orientation};
  for (let k = 0; k + 1 < path.length; k++) {
    const a = path[k], b = path[k + 1];
    if (tau <= b.t) {
      const s = b.t > a.t ? (tau - a.t) / (b.t - a.t) : 1;
      return {position: lerp(a.position, b.position, s), orientation: slerp(a.orientation, b.orientation, s)};
    }
  }
  const last = path[path.length - 1];
  return {position: last.position, orientation: last.orientation};
}

/**
 * What every moving body looks like at time `t`: {bodyId: {state, position?, orientation?,
 * opacity?, failed?}} for the bodies of the sequence; bodies not listed stay as they are.
 * state is 'home' (not moved yet), 'moving', 'failed' or 'gone'. `index` is the current step.
 */
export function frameAt(timeline, t) {
  const bodies = {};
  let index = -1;
  for (let i = 0; i < timeline.steps.length; i++) {
    const s = timeline.steps[i];
    const id = s.step.body;
    if (t < s.start) {
      bodies[id] = {state: 'home'};
      continue;
    }
    index = i;
    const tau = t - s.start;
    if (tau >= s.duration - 1e-9) {
      bodies[id] = {state: 'gone'};
    } else if (!s.step.found) {
      bodies[id] = {state: 'failed'};
    } else if (tau <= s.travel || s.step.path.length === 0) {
      bodies[id] = {state: 'moving', ...poseOnPath(s.step.path, tau), opacity: 1};
    } else {
      const end = poseOnPath(s.step.path, s.travel);
      const e = Math.min((tau - s.travel) / EXIT_SECONDS, 1);
      const eased = e * e;
      bodies[id] = {
        state: 'moving',
        position: end.position.map((v, k) => v + s.exitDir[k] * s.exitLength * eased),
        orientation: end.orientation,
        opacity: 1 - e,
      };
    }
  }
  return {bodies, index};
}

/** Drives a timeline in real time: play, pause, seek, speed; calls `render(frame, t)`. */
export class Player {
  constructor(render) {
    this.render = render;
    this.timeline = null;
    this.time = 0;
    this.speed = 1;
    this.playing = false;
    this._last = 0;
    this._raf = 0;
  }

  load(timeline) {
    this.pause();
    this.timeline = timeline;
    this.seek(0);
  }

  play() {
    if (!this.timeline || this.playing) return;
    if (this.time >= this.timeline.duration) this.time = 0;
    this.playing = true;
    this._last = performance.now();
    const tick = (now) => {
      if (!this.playing) return;
      this.time = Math.min(this.time + ((now - this._last) / 1000) * this.speed, this.timeline.duration);
      this._last = now;
      this._emit();
      if (this.time >= this.timeline.duration) {
        this.playing = false;
        this._emit();
        return;
      }
      this._raf = requestAnimationFrame(tick);
    };
    this._raf = requestAnimationFrame(tick);
    this._emit();
  }

  pause() {
    this.playing = false;
    cancelAnimationFrame(this._raf);
    if (this.timeline) this._emit();
  }

  seek(t) {
    if (!this.timeline) return;
    this.time = Math.max(0, Math.min(t, this.timeline.duration));
    this._last = performance.now();
    this._emit();
  }

  _emit() {
    this.render(frameAt(this.timeline, this.time), this.time);
  }
}
