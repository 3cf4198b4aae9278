//! The shaped command's ramp: jerk- and acceleration-limited, shared by the command shaper
//! (which produces it) and the predictive formulation (which predicts it over its horizon).

/// One tick of a jerk- and acceleration-limited ramp of `value` (with its rate `rate`) toward
/// `goal`: the rate moves toward the largest one from which ramping it down at `jerk` still stops
/// at the goal — `r² / (2 J) + r dt / 2 = |e|` (the discrete ramp-down), capped at `max_rate` — by
/// at most `jerk · dt`. The tick that lands on the goal sets the rate that lands exactly (the rate
/// then changes by at most `2 · jerk · dt`, on that one tick) and returns the goal itself. A goal
/// that moves mid-ramp can be overshot by the rate's ramp-down, `r² / (2 J)`. Written here because
/// the Rust ports of Ruckig (`rsruckig`, `ruckig`) solve the general time-optimal multi-DoF problem
/// (position targets, waypoints, `Vec` parameters), while the MPC has to replay this exact per-tick
/// recursion over its horizon (`mpc::Mpc`); the recursion is a few lines, so it is written here and
/// checked against the closed-form minimum time (attendant-control's `tests/command_shaping.rs`),
/// not against Ruckig's velocity interface. Returns the new value and rate; non-finite inputs or
/// `dt = 0` hold the value with zero rate.
pub fn jerk_limited(
    value: f64,
    rate: f64,
    goal: f64,
    max_rate: f64,
    jerk: f64,
    dt: f64,
) -> (f64, f64) {
    if !(dt > 0.0 && [value, rate, goal].iter().all(|v| v.is_finite())) {
        return (if value.is_finite() { value } else { 0.0 }, 0.0);
    }
    let e = goal - value;
    let half = 0.5 * jerk * dt;
    let reachable = -half + (half * half + 2.0 * jerk * e.abs()).sqrt();
    let target = reachable.min(max_rate).copysign(e);
    let step = jerk * dt;
    let r = (rate + (target - rate).clamp(-step, step)).clamp(-max_rate, max_rate);
    let next = value + r * dt;
    let crossed = (goal - next) * e < 0.0;
    let lands = (goal - next).abs() < 1e-12
        || (crossed && r.abs() <= step * (1.0 + 1e-9))
        || (e == 0.0 && rate == 0.0);
    if lands {
        // land exactly on the goal (not `value + rate · dt`, which rounds off it)
        let landing = e / dt;
        if landing.abs() <= max_rate {
            return (goal, landing);
        }
        let capped = landing.clamp(-max_rate, max_rate);
        return (value + capped * dt, capped);
    }
    (next, r)
}
