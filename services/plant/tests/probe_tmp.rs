use nalgebra::{UnitQuaternion, Vector3};
use skyloop_plant::*;
use skyloop_types::Vehicle;
fn lowest(s: &PlantState, half: &[f64; 3]) -> f64 {
    let r = s.q.to_rotation_matrix();
    s.p.z - (0..3).map(|j| r[(2, j)].abs() * half[j]).sum::<f64>()
}
#[test]
fn probe() {
    let veh = Vehicle::default();
    let half = veh.collision_half_extents_m;
    for q0 in [UnitQuaternion::identity(), UnitQuaternion::from_euler_angles(0.1745, 0.0873, 0.3)] {
        let mut init = PlantState { q: q0, ..PlantState::at_rest(Vector3::zeros()) };
        init.p.z = 0.5 - lowest(&init, &half);
        let mut plant = Plant::new(&veh, &init, 1e-3).unwrap();
        for k in 0..3000 {
            plant.step(&Command::default(), &Vector3::zeros());
            let s = plant.state();
            if (310..420).contains(&k) && k % 3 == 0 || k % 250 == 0 {
                let tilt = (s.q * Vector3::z()).angle(&Vector3::z());
                println!("{k} low={:.5} z={:.5} vz={:.4} w={:.3} tilt={:.4} g={}", lowest(&s,&half), s.p.z, s.v.z, s.omega.norm(), tilt, s.on_ground);
            }
        }
    }
}
