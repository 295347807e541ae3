// What a recording holds over the gait cycle: the averaged cycle when it has complete strides.

/** {cycle, strides, usable}: usable is the cycle when it has at least one complete stride. */
export function gaitCycle(recording) {
  const cycle = recording ? recording.gait_cycle : null;
  // strides per leg ({left: {strides}, right: {strides}}), or one count for both
  const strides = !cycle ? null : cycle.strides ?? Math.max(
    (cycle.left && cycle.left.strides) || 0, (cycle.right && cycle.right.strides) || 0);
  return { cycle, strides, usable: cycle && strides !== 0 ? cycle : null };
}
