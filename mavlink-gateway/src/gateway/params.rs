//! Parameters: PARAM_REQUEST_LIST, PARAM_REQUEST_READ, PARAM_SET, answered with PARAM_VALUE.
//! Writes are range-checked; a refused write answers with the value still in force.

use mavlink::dialects::common::*;

use super::Gateway;
use crate::vehicle::Vehicle;

impl Gateway {
    /// PARAM_REQUEST_LIST: every parameter, in index order.
    pub(super) fn param_request_list<V: Vehicle>(&mut self, v: &V) {
        let n = v.params().len();
        for i in 0..n {
            self.param_value(v, i);
        }
    }

    /// PARAM_REQUEST_READ, by index or (index -1) by name.
    pub(super) fn param_request_read<V: Vehicle>(&mut self, v: &V, r: &PARAM_REQUEST_READ_DATA) {
        let idx = if r.param_index >= 0 {
            Some(r.param_index as usize).filter(|i| *i < v.params().len())
        } else {
            let name = r.param_id.to_str().unwrap_or("");
            v.params().iter().position(|p| p.name == name)
        };
        match idx {
            Some(i) => self.param_value(v, i),
            None => {
                self.counters.refused_params += 1;
                let name = r.param_id.to_str().unwrap_or("?").to_owned();
                self.text(
                    MavSeverity::MAV_SEVERITY_WARNING,
                    format!("No parameter {name} (index {})", r.param_index),
                );
            }
        }
    }

    fn param_value<V: Vehicle>(&mut self, v: &V, index: usize) {
        let params = v.params();
        let Some(info) = params.get(index) else {
            return;
        };
        let value = v.get_param(info.name).unwrap_or(f32::NAN);
        self.out.push(MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: value,
            param_count: params.len() as u16,
            param_index: index as u16,
            param_id: info.name.into(),
            param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
        }));
    }

    pub(super) fn param_set<V: Vehicle>(&mut self, v: &mut V, s: &PARAM_SET_DATA) {
        let name = s.param_id.to_str().unwrap_or("").to_owned();
        let Some(index) = v.params().iter().position(|p| p.name == name) else {
            self.counters.refused_params += 1;
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("No parameter {name}"),
            );
            return;
        };
        let info = v.params()[index];
        let value = s.param_value;
        let refusal = if !value.is_finite() {
            Some(format!("{name}: value is not finite"))
        } else if !(info.min..=info.max).contains(&value) {
            Some(format!(
                "{name}={value} outside [{}, {}]",
                info.min, info.max
            ))
        } else {
            v.set_param(&name, value)
                .err()
                .map(|e| format!("{name}: {e}"))
        };
        if let Some(why) = refusal {
            self.counters.refused_params += 1;
            self.text(
                MavSeverity::MAV_SEVERITY_WARNING,
                format!("Param refused: {why}"),
            );
        }
        // PARAM_VALUE with the value now in force (the old one after a refusal).
        self.param_value(v, index);
    }
}

#[cfg(test)]
mod tests {
    use super::super::testkit::*;
    use super::super::Gateway;
    use mavlink::dialects::common::*;

    #[test]
    fn parameters_read_set_and_refuse() {
        let (mut gw, mut v, mut g) = (Gateway::new(Default::default()), mock(), Gcs::new(None));
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
                target_system: 1,
                target_component: 1,
            }),
        );
        let values: Vec<_> = out
            .iter()
            .filter_map(|m| match m {
                MavMessage::PARAM_VALUE(p) => Some((
                    p.param_id.to_str().unwrap().to_owned(),
                    p.param_value,
                    p.param_index,
                    p.param_count,
                )),
                _ => None,
            })
            .collect();
        assert_eq!(
            values,
            vec![("SMC_LAM_X".into(), 1.5, 0, 2), ("NDO_L".into(), 5.0, 1, 2)]
        );

        let set = |value: f32| {
            MavMessage::PARAM_SET(PARAM_SET_DATA {
                param_value: value,
                target_system: 1,
                target_component: 1,
                param_id: "SMC_LAM_X".into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            })
        };
        let out = g.send(&mut gw, &mut v, set(2.5));
        assert_eq!(v.gain, 2.5);
        assert!(matches!(&out[..], [MavMessage::PARAM_VALUE(p)] if p.param_value == 2.5));
        for bad in [99.0, -1.0, f32::NAN, f32::INFINITY] {
            let out = g.send(&mut gw, &mut v, set(bad));
            assert_eq!(v.gain, 2.5, "old value kept after {bad}");
            assert_eq!(texts(&out).len(), 1);
            assert!(out
                .iter()
                .any(|m| matches!(m, MavMessage::PARAM_VALUE(p) if p.param_value == 2.5)));
        }
        let out = g.send(
            &mut gw,
            &mut v,
            MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: 1,
                target_component: 1,
                param_id: "NDO_L".into(),
            }),
        );
        assert!(matches!(&out[..], [MavMessage::PARAM_VALUE(p)] if p.param_index == 1));
        assert_eq!(gw.counters().refused_params, 4);
    }
}
