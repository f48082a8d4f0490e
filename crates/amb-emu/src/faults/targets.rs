//! What a fault acts on: its `target` resolved against the rig (sensors, AMB coils,
//! touchdown bearings) and the emulator's messages, once at start-up.

use super::*;

/// `sensor.<name>` or `sensor.<name>.x|y`: the readings a sensor fault acts on.
pub(super) fn sensor(s: &FaultSpec, rig: &Rig) -> Result<Act> {
    let parts: Vec<&str> = s.target.split('.').collect();
    let sensor = |n: &str| {
        rig.sensors
            .iter()
            .position(|x| x.name == n)
            .ok_or_else(|| spec_error(s, format!("no [[sensor]] named `{n}`")))
    };
    let mask = match parts.as_slice() {
        ["sensor", n] => 0b11 << (2 * sensor(n)?),
        ["sensor", n, "x"] => 1 << (2 * sensor(n)?),
        ["sensor", n, "y"] => 1 << (2 * sensor(n)? + 1),
        _ => {
            return Err(spec_error(
                s,
                format!(
                    "`{}`: a sensor fault targets sensor.<name> or \
                     sensor.<name>.x|y",
                    s.target
                ),
            ))
        }
    };
    Ok(Act::Sensor { mask })
}

/// `message.<name>`, the loop message (no target) or `all` (bus.stop only): the frames a bus
/// fault acts on.
pub(super) fn message(s: &FaultSpec, endpoint: &EmulatorEndpoint) -> Result<Act> {
    let loop_out = (0..endpoint.outputs()).find(|&i| endpoint.output_is_loop(i));
    let name = s.target.strip_prefix("message.").unwrap_or(&s.target);
    let (out, all) = match name {
        "" => (
            loop_out.ok_or_else(|| spec_error(s, "the mapping sends no loop message".into()))?,
            false,
        ),
        "all" if matches!(s.kind, FaultKind::BusStop) => (usize::MAX, true),
        n => (
            (0..endpoint.outputs())
                .find(|&i| endpoint.output_name(i) == n)
                .ok_or_else(|| spec_error(s, format!("the emulator sends no message `{n}`")))?,
            false,
        ),
    };
    if matches!(s.kind, FaultKind::BusCounter { .. })
        && !all
        && endpoint.output_counter(out).is_none()
    {
        return Err(spec_error(
            s,
            format!(
                "message {} has no rolling counter",
                endpoint.output_name(out)
            ),
        ));
    }
    let id = if all { 0 } else { endpoint.output_id(out) };
    Ok(Act::Bus { id, all, out })
}

/// `coil.<bearing>[.<x|y>[.plus|minus]]` or `all`: the AMB axes (and coil side) an amplifier
/// or coil fault acts on; `axes` of the plant.
pub(super) fn coils(s: &FaultSpec, bearings: &[&str], axes: usize) -> Result<Act> {
    let parts: Vec<&str> = s.target.split('.').collect();
    let bearing = |n: &str| {
        bearings
            .iter()
            .position(|b| *b == n)
            .filter(|b| 2 * b + 1 < axes)
            .ok_or_else(|| spec_error(s, format!("no AMB [[bearing]] named `{n}`")))
    };
    let axis = |b: usize, xy: &str| match xy {
        "x" => Ok(2 * b),
        "y" => Ok(2 * b + 1),
        _ => Err(spec_error(s, format!("axis `{xy}` is not x or y"))),
    };
    let coil = matches!(s.kind, FaultKind::CoilOpen);
    let (mask, side) = match (parts.as_slice(), coil) {
        (["all"], false) => ((1u64 << axes) - 1, 0),
        (["coil", b], false) => (0b11 << (2 * bearing(b)?), 0),
        (["coil", b, xy], false) => (1 << axis(bearing(b)?, xy)?, 0),
        (["coil", b, xy, pm @ ("plus" | "minus")], true) => {
            (1 << axis(bearing(b)?, xy)?, usize::from(*pm == "minus"))
        }
        _ => {
            return Err(spec_error(
                s,
                format!(
                    "`{}`: {} targets {}",
                    s.target,
                    s.kind.name(),
                    if coil {
                        "coil.<bearing>.<x|y>.plus|minus"
                    } else {
                        "coil.<bearing>, coil.<bearing>.<x|y> or all"
                    }
                ),
            ))
        }
    };
    Ok(Act::Axis { mask, side })
}

/// `touchdown.<k>`: the catcher a rub displaces.
pub(super) fn touchdown(s: &FaultSpec, touchdowns: usize) -> Result<Act> {
    let j = s
        .target
        .strip_prefix("touchdown.")
        .and_then(|k| k.parse::<usize>().ok())
        .filter(|j| *j < touchdowns)
        .ok_or_else(|| {
            spec_error(
                s,
                format!(
                    "`{}`: a rub targets touchdown.<k>, k = 0 … {} in \
                     [[touchdown]] order",
                    s.target,
                    touchdowns.saturating_sub(1)
                ),
            )
        })?;
    Ok(Act::Touchdown { j })
}
