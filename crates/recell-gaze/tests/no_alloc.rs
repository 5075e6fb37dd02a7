//! After construction, the controller's step, the filters and the row
//! parser allocate nothing.

use nalgebra::{Point3, Vector2};
use recell_gaze::controller::ur5_home_q;
use recell_gaze::openface::RowOutcome;
use recell_gaze::{Columns, FilterSpec, FollowerConfig, GazeFilter, GazeFollower, GazeInput, ReaderConfig, SimUr5};

#[global_allocator]
static GLOBAL: recell_testkit::CountingAllocator = recell_testkit::CountingAllocator;

#[test]
fn hot_paths_allocate_nothing() {
    let chain = recell_kin::ur5().with_tool(recell_kin::catalog::rg2_tool());
    let mut follower = GazeFollower::new(chain.clone(), FollowerConfig::default()).unwrap();
    let mut arm = SimUr5::new(&chain, ur5_home_q());
    let mut filters: Vec<GazeFilter> =
        ["none", "mean:5", "mean:10", "one-euro:1,0.1", "saccade-reset:3,4", "saccade-reset:3,4,0"]
            .iter()
            .map(|s| GazeFilter::new(s.parse::<FilterSpec>().unwrap(), 1.0).unwrap())
            .collect();
    let header = "frame,face_id,timestamp,confidence,success,gaze_0_x,gaze_0_y,gaze_0_z,gaze_1_x,gaze_1_y,\
                  gaze_1_z,gaze_angle_x,gaze_angle_y,pose_Tx,pose_Ty,pose_Tz,pose_Rx,pose_Ry,pose_Rz";
    let columns = Columns::parse(header, 1).unwrap();
    let row = "12,0,0.400,0.98,1,0.1,0.2,-0.97,0.1,0.2,-0.97,0.1,0.2,10.0,20.0,600.0,0.1,0.0,0.0";
    let reader = ReaderConfig::default();
    let z = follower.work_z();
    let inputs = [
        GazeInput::Point(Point3::new(-0.6, 0.2, z)),
        GazeInput::Point(Point3::new(-1.7, 0.0, z)),
        GazeInput::Away,
        GazeInput::Stale,
    ];
    let before = recell_testkit::allocations();
    for k in 0..4000 {
        let input = inputs[(k / 500) % inputs.len()];
        let out = follower.step(arm.q(), input, 1.0 / 125.0);
        arm.step(&out.qdot, 1.0 / 125.0);
        for f in &mut filters {
            // A staircase with a little deterministic scatter: rests, jumps
            // and outliers for the saccade-reset filter.
            let scatter = 0.003 * ((k * 7919) % 11) as f64 + if k % 97 == 0 { 0.3 } else { 0.0 };
            f.filter(k as f64 * 0.04, Vector2::new(0.1 * (k / 50) as f64 + scatter, 0.2));
        }
        assert!(matches!(columns.parse_row(row, &reader), RowOutcome::Sample(_)));
    }
    let after = recell_testkit::allocations();
    assert_eq!(after - before, 0);
}
