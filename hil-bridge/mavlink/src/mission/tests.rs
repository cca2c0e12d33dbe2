use super::*;

const STATION: (u8, u8) = (255, 190);

#[allow(deprecated)]
fn waypoint(seq: u16, p: [f64; 3]) -> Item {
    let home = Home::default();
    let (lat, lon, _) = telemetry::geodetic(&home, p);
    Item {
        seq,
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        command: MavCmd::MAV_CMD_NAV_WAYPOINT,
        current: u8::from(seq == 0),
        autocontinue: 1,
        param4: f32::NAN,
        x: (lat * 1e7).round() as i32,
        y: (lon * 1e7).round() as i32,
        z: p[2] as f32,
        target_system: 1,
        target_component: 1,
        ..Default::default()
    }
}

fn count(n: u16) -> MavMessage {
    MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
        target_system: 1,
        target_component: 1,
        count: n,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        opaque_id: 0,
    })
}

fn asked(r: &Reply) -> Option<u16> {
    match r.send.as_slice() {
        [MavMessage::MISSION_REQUEST_INT(q)] => Some(q.seq),
        _ => None,
    }
}

fn acked(r: &Reply) -> Option<MavMissionResult> {
    match r.send.as_slice() {
        [MavMessage::MISSION_ACK(a)] => Some(a.mavtype),
        _ => None,
    }
}

fn fine(_: &Step) -> Result<(), String> {
    Ok(())
}

#[test]
fn upload_asks_for_each_item_then_download_gives_them_back() {
    let home = Home::default();
    let mut m = Mission::new(&MissionProtocol::default());
    let items: Vec<Item> = (0..3)
        .map(|i| waypoint(i, [f64::from(i), 1.0, 2.5]))
        .collect();
    let r = m.handle(&count(3), STATION, 0.0, None, &home, fine);
    assert_eq!(asked(&r), Some(0));
    // A lost request is asked again after the timeout.
    assert_eq!(asked(&m.tick(0.1)), None);
    assert_eq!(asked(&m.tick(1.0)), Some(0));
    for (i, item) in items.iter().enumerate() {
        let r = m.handle(
            &MavMessage::MISSION_ITEM_INT(item.clone()),
            STATION,
            1.0,
            None,
            &home,
            fine,
        );
        if i < 2 {
            assert_eq!(asked(&r), Some(i as u16 + 1));
        } else {
            assert_eq!(acked(&r), Some(MavMissionResult::MAV_MISSION_ACCEPTED));
            assert!(r.changed);
        }
    }
    let r = m.handle(
        &MavMessage::MISSION_REQUEST_LIST(MISSION_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }),
        STATION,
        2.0,
        None,
        &home,
        fine,
    );
    assert!(matches!(&r.send[..], [MavMessage::MISSION_COUNT(c)] if c.count == 3));
    for item in &items {
        let r = m.handle(
            &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                target_system: 1,
                target_component: 1,
                seq: item.seq,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            }),
            STATION,
            2.0,
            None,
            &home,
            fine,
        );
        let [MavMessage::MISSION_ITEM_INT(back)] = &r.send[..] else {
            panic!("{r:?}")
        };
        let want = Item {
            target_system: STATION.0,
            target_component: STATION.1,
            ..item.clone()
        };
        // NaN is not equal to itself: compare its bits.
        assert_eq!(back.param4.to_bits(), want.param4.to_bits());
        assert_eq!(
            Item {
                param4: 0.0,
                ..back.clone()
            },
            Item {
                param4: 0.0,
                ..want
            }
        );
    }
    // The waypoints mean what they say: ENU from home, above home.
    let Ok(Step::Waypoint { p, .. }) = Step::of(&items[2], &home) else {
        panic!()
    };
    assert!((p[0] - 2.0).abs() < 0.02 && (p[1] - 1.0).abs() < 0.02 && p[2] == 2.5);
}

#[test]
fn unsupported_items_busy_missions_and_silent_stations_are_refused() {
    let home = Home::default();
    let mut m = Mission::new(&MissionProtocol::default());
    m.handle(&count(1), STATION, 0.0, None, &home, fine);
    let mut item = waypoint(0, [1.0, 1.0, 2.0]);
    item.command = MavCmd::MAV_CMD_DO_CHANGE_SPEED;
    let r = m.handle(
        &MavMessage::MISSION_ITEM_INT(item),
        STATION,
        0.1,
        None,
        &home,
        fine,
    );
    assert_eq!(acked(&r), Some(MavMissionResult::MAV_MISSION_UNSUPPORTED));
    assert!(r.say.unwrap().contains("MAV_CMD_DO_CHANGE_SPEED"));
    let mut item = waypoint(0, [1.0, 1.0, 2.0]);
    item.frame = MavFrame::MAV_FRAME_LOCAL_NED;
    m.handle(&count(1), STATION, 0.0, None, &home, fine);
    let r = m.handle(
        &MavMessage::MISSION_ITEM_INT(item),
        STATION,
        0.1,
        None,
        &home,
        fine,
    );
    assert_eq!(
        acked(&r),
        Some(MavMissionResult::MAV_MISSION_UNSUPPORTED_FRAME)
    );
    // Outside the fence: denied with the checker's reason.
    m.handle(&count(1), STATION, 0.0, None, &home, fine);
    let r = m.handle(
        &MavMessage::MISSION_ITEM_INT(waypoint(0, [100.0, 0.0, 2.0])),
        STATION,
        0.1,
        None,
        &home,
        |_| Err("outside the geofence".into()),
    );
    assert_eq!(acked(&r), Some(MavMissionResult::MAV_MISSION_DENIED));
    assert!(m.items().is_empty());
    let r = m.handle(&count(2), STATION, 0.0, Some("flying it"), &home, fine);
    assert_eq!(acked(&r), Some(MavMissionResult::MAV_MISSION_DENIED));
    // A station that stops sending: asked again, then cancelled.
    m.handle(&count(2), STATION, 0.0, None, &home, fine);
    let retries = MissionProtocol::default().retries;
    for i in 1..=retries {
        assert_eq!(asked(&m.tick(f64::from(i))), Some(0));
    }
    assert_eq!(
        acked(&m.tick(f64::from(retries + 1))),
        Some(MavMissionResult::MAV_MISSION_OPERATION_CANCELLED)
    );
}
