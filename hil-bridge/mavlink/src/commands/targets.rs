//! SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT, read as PX4's offboard mode reads them: a
//! position target (velocities, accelerations and rates ignored), its yaw or none.

use mavlink::dialects::common::{
    MavFrame, MavResult, PositionTargetTypemask, SET_POSITION_TARGET_GLOBAL_INT_DATA,
    SET_POSITION_TARGET_LOCAL_NED_DATA,
};
use skyloop_bridge::command::Setpoint;

use super::{Body, Decoder, Request, Where};
use crate::profile::Flight;
use crate::{frames, telemetry};

impl Decoder<'_> {
    /// A target's heading: `yaw` (NED, rad) unless the mask ignores it, then the reference's.
    fn target_yaw(&self, mask: PositionTargetTypemask, yaw: f32) -> Result<f64, String> {
        if mask.contains(PositionTargetTypemask::POSITION_TARGET_TYPEMASK_YAW_IGNORE) {
            self.reference
                .map(|r| r.yaw)
                .ok_or_else(|| "no reference from the vehicle yet".to_string())
        } else {
            Ok(frames::yaw(f64::from(yaw)))
        }
    }

    fn refuse_target(why: String) -> Request {
        Request::Refuse {
            ack: None,
            result: MavResult::MAV_RESULT_DENIED,
            why,
        }
    }

    /// Whether a position target has a position: only positions are flown.
    fn has_position(mask: PositionTargetTypemask) -> bool {
        let position = PositionTargetTypemask::POSITION_TARGET_TYPEMASK_X_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Y_IGNORE
            | PositionTargetTypemask::POSITION_TARGET_TYPEMASK_Z_IGNORE;
        !mask.intersects(position)
    }

    /// SET_POSITION_TARGET_LOCAL_NED: a go-to in the local NED frame (position, optionally
    /// heading; velocity and acceleration targets are not flown), reported as OFFBOARD.
    pub(super) fn position_target(&self, t: &SET_POSITION_TARGET_LOCAL_NED_DATA) -> Request {
        if t.coordinate_frame != MavFrame::MAV_FRAME_LOCAL_NED {
            return Self::refuse_target(format!(
                "position target in {:?}: only MAV_FRAME_LOCAL_NED",
                t.coordinate_frame
            ));
        }
        if !Self::has_position(t.type_mask) {
            return Self::refuse_target(
                "position target without a position: only positions are flown".into(),
            );
        }
        let yaw = match self.target_yaw(t.type_mask, t.yaw) {
            Ok(y) => y,
            Err(why) => return Self::refuse_target(why),
        };
        let ned = [f64::from(t.x), f64::from(t.y), f64::from(t.z)];
        Request::Fly {
            command: Body::Setpoint(Setpoint::Position {
                p: frames::world(ned),
                yaw,
            }),
            ack: None,
            flight: Some(Flight::Offboard),
            say: None,
        }
    }

    /// SET_POSITION_TARGET_GLOBAL_INT: a go-to on the map, reported as OFFBOARD.
    pub(super) fn global_target(&self, t: &SET_POSITION_TARGET_GLOBAL_INT_DATA) -> Request {
        if !Self::has_position(t.type_mask) {
            return Self::refuse_target(
                "position target without a position: only positions are flown".into(),
            );
        }
        let w = match self.global(t.coordinate_frame, t.lat_int, t.lon_int, t.alt) {
            Ok(Where {
                lat: Some(lat),
                lon: Some(lon),
                amsl: Some(amsl),
            }) => (lat, lon, amsl),
            Ok(_) => return Self::refuse_target("position target without a position".into()),
            Err(why) => return Self::refuse_target(format!("position target in {why}")),
        };
        let yaw = match self.target_yaw(t.type_mask, t.yaw) {
            Ok(y) => y,
            Err(why) => return Self::refuse_target(why),
        };
        Request::Fly {
            command: Body::Setpoint(Setpoint::Position {
                p: telemetry::local(self.home, w.0, w.1, w.2),
                yaw,
            }),
            ack: None,
            flight: Some(Flight::Offboard),
            say: None,
        }
    }
}
