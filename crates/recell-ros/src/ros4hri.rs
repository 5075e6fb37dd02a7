//! The operator from ROS4HRI (REP 155) body trackers
//! (`[ros] skeleton = "ros4hri"`): `hri_fullbody`, `hri_body_detect`.
//!
//! What such a tracker publishes (REP 155, "Body Identifier", "Bodies",
//! "Body Frames"; ros4hri/hri_fullbody `fullbody_detector.py`,
//! ros4hri/hri_body_detect `multibody_detector.py`):
//!
//! - the ids of the bodies tracked now, `hri_msgs/IdsList` on
//!   `/humans/bodies/tracked` (reliable, volatile, depth 1), with every
//!   processed image;
//! - per body, `body_<id>` on `/tf`: the mid-point of the hips, x forward,
//!   z up, its parent the frame of the camera image the body was found in;
//! - per body, a `robot_state_publisher` that turns
//!   `/humans/bodies/<id>/joint_states` into the links of
//!   human_description's URDF (`urdf/human-tpl.xacro`), each named
//!   `<link>_<id>`: the revolute joints on `/tf` with every joint state,
//!   the fixed ones (`torso`, `head`, `l_wrist`, `r_wrist`, `l_ankle`,
//!   `r_ankle`) once on `/tf_static` (transient local).
//!
//! [`HriBodies`] keeps, per body, the latest transform of each of the
//! URDF's links ([`Link`]) with its parent, from `/tf` and `/tf_static`; a
//! link may hang from any other link of the same body (the URDF's tree, or
//! every link straight under `body_<id>`), and `body_<id>` from one of the
//! cameras (`body_frames`). [`HriOperator`] follows one operator per
//! camera, by id, and composes its links into the runtime's 25-joint
//! skeleton ([`skeleton`]). The frames of a body that the tracked list
//! does not name are kept but never make an operator.

use std::time::Instant;

use nalgebra::{Isometry3, Point3};
use recell_core::skeleton::{JOINT_COUNT, JointId, SkeletonFrame, TrackingState};

use crate::msg::{IdsList, TFMessage, Time};
use crate::pose_source::isometry;

/// Most bodies kept at once (and ids accepted in one tracked list).
pub const MAX_BODIES: usize = 16;

/// Longest body id accepted, bytes (REP 155 suggests five characters).
pub const MAX_ID_BYTES: usize = 64;

/// The farthest a body (`body_<id>`) may be from its camera, m: beyond what
/// any body tracker measures.
pub const MAX_RANGE_M: f64 = 20.0;

/// The nearest a body may be to its camera, m. `hri_fullbody` puts a body
/// whose position it could not estimate at the camera's origin.
pub const MIN_RANGE_M: f64 = 0.1;

/// The longest transform between two links of one body, m: more than any
/// human link, and more than a raised hand's distance from the hips.
pub const MAX_LINK_OFFSET_M: f64 = 1.5;

/// The hand's length (wrist to finger tip) per forearm length (elbow to
/// wrist): 0.108 H / 0.146 H, the segment lengths per body height H of
/// Drillis and Contini (1966) as tabulated by D. A. Winter, *Biomechanics
/// and Motor Control of Human Movement*, fig. 4.1.
pub const HAND_PER_FOREARM: f64 = 0.108 / 0.146;

/// The links of human_description's URDF (REP 155, "Kinematic Model of
/// the Human") that recell reads, each published as `<name>_<id>`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Link {
    Body,
    Waist,
    Torso,
    RHead,
    YHead,
    PHead,
    Head,
    LYShoulder,
    LPShoulder,
    LShoulder,
    LElbow,
    LWrist,
    RYShoulder,
    RPShoulder,
    RShoulder,
    RElbow,
    RWrist,
    LYHip,
    LPHip,
    LHip,
    LKnee,
    LAnkle,
    RYHip,
    RPHip,
    RHip,
    RKnee,
    RAnkle,
}

/// Number of [`Link`]s.
pub const LINK_COUNT: usize = 27;

impl Link {
    /// Every link, in the order of their slots.
    pub const ALL: [Link; LINK_COUNT] = {
        use Link::*;
        [
            Body, Waist, Torso, RHead, YHead, PHead, Head, LYShoulder, LPShoulder, LShoulder, LElbow, LWrist,
            RYShoulder, RPShoulder, RShoulder, RElbow, RWrist, LYHip, LPHip, LHip, LKnee, LAnkle, RYHip, RPHip, RHip,
            RKnee, RAnkle,
        ]
    };

    /// The URDF's name of the link, without the body id.
    pub fn name(self) -> &'static str {
        use Link::*;
        match self {
            Body => "body",
            Waist => "waist",
            Torso => "torso",
            RHead => "r_head",
            YHead => "y_head",
            PHead => "p_head",
            Head => "head",
            LYShoulder => "l_y_shoulder",
            LPShoulder => "l_p_shoulder",
            LShoulder => "l_shoulder",
            LElbow => "l_elbow",
            LWrist => "l_wrist",
            RYShoulder => "r_y_shoulder",
            RPShoulder => "r_p_shoulder",
            RShoulder => "r_shoulder",
            RElbow => "r_elbow",
            RWrist => "r_wrist",
            LYHip => "l_y_hip",
            LPHip => "l_p_hip",
            LHip => "l_hip",
            LKnee => "l_knee",
            LAnkle => "l_ankle",
            RYHip => "r_y_hip",
            RPHip => "r_p_hip",
            RHip => "r_hip",
            RKnee => "r_knee",
            RAnkle => "r_ankle",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// A frame name as tf2 compares them: without a leading slash.
fn frame(name: &str) -> &str {
    name.strip_prefix('/').unwrap_or(name)
}

/// The link and body id a frame names (`l_wrist_ab3d5` → `LWrist`,
/// `ab3d5`), or None for a frame of no body.
pub fn parse_frame(name: &str) -> Option<(Link, &str)> {
    let name = frame(name);
    Link::ALL.iter().find_map(|&link| {
        let id = name.strip_prefix(link.name())?.strip_prefix('_')?;
        (!id.is_empty()).then_some((link, id))
    })
}

/// What a link hangs from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Parent {
    /// The camera with this index (`body_frames`): `body_<id>` only.
    Camera(usize),
    /// Another link of the same body.
    Link(Link),
}

/// The latest transform of one link.
#[derive(Debug, Clone, Copy)]
struct Edge {
    parent: Parent,
    parent_from_child: Isometry3<f64>,
    stamp: Time,
    received: Instant,
    is_static: bool,
}

/// One body's links.
#[derive(Debug, Clone)]
struct BodyLinks {
    id: String,
    tracked: bool,
    edges: [Option<Edge>; LINK_COUNT],
    /// When a transform of it last arrived.
    updated: Option<Instant>,
}

/// The tracked ids and every body's links, as they arrive.
#[derive(Debug, Clone)]
pub struct HriBodies {
    cameras: Vec<String>,
    bodies: Vec<BodyLinks>,
    version: u64,
}

impl HriBodies {
    /// A store for bodies seen by the cameras named `camera_frames` (the
    /// parents `body_<id>` may have; the i-th is camera i).
    pub fn new(camera_frames: &[String]) -> Self {
        Self {
            cameras: camera_frames.iter().map(|f| frame(f).to_string()).collect(),
            bodies: Vec::with_capacity(MAX_BODIES),
            version: 0,
        }
    }

    /// Counts every change (a list or a transform taken), so that a reader
    /// knows when to look again.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// The ids tracked now, in slot order.
    pub fn tracked(&self) -> impl Iterator<Item = &str> + '_ {
        self.bodies.iter().filter(|b| b.tracked).map(|b| b.id.as_str())
    }

    /// The slot of `id`, making one (in a free slot, or in place of the
    /// body not tracked that was updated longest ago) when it has none.
    fn slot(&mut self, id: &str) -> Option<usize> {
        if let Some(k) = self.bodies.iter().position(|b| b.id == id) {
            return Some(k);
        }
        let fresh = BodyLinks { id: id.to_string(), tracked: false, edges: [None; LINK_COUNT], updated: None };
        if self.bodies.len() < MAX_BODIES {
            self.bodies.push(fresh);
            return Some(self.bodies.len() - 1);
        }
        let k = (0..self.bodies.len()).filter(|&k| !self.bodies[k].tracked).min_by_key(|&k| self.bodies[k].updated)?;
        self.bodies[k] = fresh;
        Some(k)
    }

    /// Takes a `/humans/bodies/tracked` list: its ids become the bodies
    /// tracked; a body no longer listed is dropped (its `/tf` links
    /// forgotten; its `/tf_static` ones, which its tracker sends only once,
    /// kept while its slot is). Refuses a list with more than
    /// [`MAX_BODIES`] ids, an empty, overlong or repeated id, or one with a
    /// slash or white space (ids are parts of frame and topic names).
    pub fn take_tracked(&mut self, list: &IdsList) -> Result<(), String> {
        if list.ids.len() > MAX_BODIES {
            return Err(format!("{} ids, more than {MAX_BODIES} bodies", list.ids.len()));
        }
        for (k, id) in list.ids.iter().enumerate() {
            if id.is_empty() || id.len() > MAX_ID_BYTES {
                return Err(format!("id {k} has {} bytes (1 to {MAX_ID_BYTES})", id.len()));
            }
            if id.contains('/') || id.chars().any(char::is_whitespace) {
                return Err(format!("id {k} '{id}' has a slash or white space"));
            }
            if list.ids[..k].contains(id) {
                return Err(format!("id '{id}' is listed twice"));
            }
        }
        for body in &mut self.bodies {
            let tracked = list.ids.contains(&body.id);
            if body.tracked && !tracked {
                for edge in &mut body.edges {
                    if edge.is_some_and(|e| !e.is_static) {
                        *edge = None;
                    }
                }
            }
            body.tracked = tracked;
        }
        for id in &list.ids {
            // Never fails: at most MAX_BODIES are tracked, the others may go.
            if let Some(k) = self.slot(id) {
                self.bodies[k].tracked = true;
            }
        }
        self.version += 1;
        Ok(())
    }

    /// Takes the body links of a `/tf` (`is_static` false) or
    /// `/tf_static` message that arrived at `received`; transforms of other
    /// frames are ignored. Returns how many links it set, or why a body's
    /// transform was refused (the others are kept): a parent that is
    /// neither a link of the same body nor, for `body_<id>`, one of the
    /// cameras; `body_<id>` on `/tf_static`; a transform that is not
    /// finite, not a rotation, or out of range ([`MIN_RANGE_M`],
    /// [`MAX_RANGE_M`], [`MAX_LINK_OFFSET_M`]); more than [`MAX_BODIES`]
    /// tracked bodies. Frames that only look like a body's (a parent of
    /// another id) are refused only for a tracked id.
    pub fn take_transforms(
        &mut self,
        message: &TFMessage,
        is_static: bool,
        received: Instant,
    ) -> Result<usize, String> {
        let mut set = 0;
        let mut refused = None;
        for t in &message.transforms {
            let Some((link, id)) = parse_frame(&t.child_frame_id) else { continue };
            let (child, parent_name) = (frame(&t.child_frame_id), frame(&t.header.frame_id));
            let tracked = self.bodies.iter().any(|b| b.tracked && b.id == id);
            let parent = if link == Link::Body {
                self.cameras.iter().position(|c| c == parent_name).map(Parent::Camera)
            } else {
                parse_frame(parent_name).filter(|(p, pid)| *pid == id && *p != link).map(|(p, _)| Parent::Link(p))
            };
            let Some(parent) = parent else {
                if tracked {
                    refused = Some(match link {
                        Link::Body => {
                            format!("'{child}' hangs from '{parent_name}', none of body_frames {:?}", self.cameras)
                        }
                        _ => format!("'{child}' hangs from '{parent_name}', not a link of body '{id}'"),
                    });
                }
                continue;
            };
            if link == Link::Body && is_static {
                refused = Some(format!("'{child}' carries the body's motion and may not be static"));
                continue;
            }
            let Some(parent_from_child) = isometry(&t.transform) else {
                refused = Some(format!("'{parent_name}' → '{child}' is not finite or not a rotation"));
                continue;
            };
            let d = parent_from_child.translation.vector.norm();
            let (low, high) = if link == Link::Body { (MIN_RANGE_M, MAX_RANGE_M) } else { (0.0, MAX_LINK_OFFSET_M) };
            if !(low..=high).contains(&d) {
                refused = Some(format!("'{parent_name}' → '{child}' is {d:.3} m long, outside {low}–{high} m"));
                continue;
            }
            let Some(k) = self.slot(id) else {
                refused = Some(format!("'{child}': more than {MAX_BODIES} bodies tracked"));
                continue;
            };
            let body = &mut self.bodies[k];
            body.edges[link.index()] =
                Some(Edge { parent, parent_from_child, stamp: t.header.stamp, received, is_static });
            body.updated = Some(received);
            self.version += 1;
            set += 1;
        }
        match refused {
            Some(why) => Err(why),
            None => Ok(set),
        }
    }

    /// The camera a tracked body is seen by and its `body_<id>` in that
    /// camera's frame, once `body_<id>` has arrived.
    fn placed(&self, k: usize) -> Option<(usize, Point3<f64>)> {
        let body = &self.bodies[k];
        let edge = body.edges[Link::Body.index()].as_ref().filter(|_| body.tracked)?;
        match edge.parent {
            Parent::Camera(c) => Some((c, Point3::from(edge.parent_from_child.translation.vector))),
            Parent::Link(_) => None,
        }
    }
}

/// A body's skeleton in its camera's frame, with the age of its motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodySkeleton {
    /// The camera (index of `body_frames`).
    pub camera: usize,
    /// The 25 joints in the camera's frame, m, with their states.
    pub joints_m: [Point3<f64>; JOINT_COUNT],
    /// How each joint was found: `Tracked` from its link, `Inferred` when
    /// placed from others, `NotTracked` when the URDF has nothing for it.
    pub states: [TrackingState; JOINT_COUNT],
    /// The oldest header stamp of the `/tf` links used.
    pub oldest_stamp: Time,
    /// The earliest arrival of the `/tf` links used.
    pub oldest_received: Instant,
}

/// Composes links up to the camera, keeping the oldest `/tf` link used.
struct Composer<'a> {
    body: &'a BodyLinks,
    camera: Option<usize>,
    oldest: Option<(Time, Instant)>,
}

impl Composer<'_> {
    /// `camera_from_link`, or which link is missing.
    fn camera_from(&mut self, link: Link) -> Result<Isometry3<f64>, String> {
        let mut camera_from = Isometry3::identity();
        let mut at = link;
        for _ in 0..=LINK_COUNT {
            let Some(edge) = self.body.edges[at.index()] else {
                return Err(format!("no transform of '{}_{}'", at.name(), self.body.id));
            };
            camera_from = edge.parent_from_child * camera_from;
            if !edge.is_static {
                let (stamp, received) = self.oldest.get_or_insert((edge.stamp, edge.received));
                if edge.stamp.as_secs() < stamp.as_secs() {
                    *stamp = edge.stamp;
                }
                *received = (*received).min(edge.received);
            }
            match edge.parent {
                Parent::Camera(c) => {
                    self.camera = Some(c);
                    return Ok(camera_from);
                }
                Parent::Link(parent) => at = parent,
            }
        }
        Err(format!("the links of body '{}' from '{}_{}' form a loop", self.body.id, link.name(), self.body.id))
    }

    fn point(&mut self, link: Link) -> Result<Point3<f64>, String> {
        Ok(self.camera_from(link)? * Point3::origin())
    }
}

/// The 25-joint skeleton of the body in `slot` of `bodies` (see
/// [`HriOperator::frames`]), or which link is missing. The URDF's links
/// give: `SpineBase` ← `body`, `SpineShoulder` ← `torso` (the shoulders'
/// line), `Neck` ← `r_head`, `Head` ← the centre of the URDF's head
/// sphere (`head` moved back onto `p_head`'s axis; `head` itself when it
/// hangs from another link), shoulders, elbows and wrists ← `*_shoulder`,
/// `*_elbow`, `*_wrist`, hips, knees and ankles ← `*_hip`, `*_knee`,
/// `*_ankle`; all `Tracked`. Inferred: `SpineMid` (midway between `body`
/// and `torso`), `HandTip*` (the forearm extended by
/// [`HAND_PER_FOREARM`]) and `Hand*` (half that). Not tracked (no link):
/// `Thumb*`, `Foot*`.
fn skeleton_of(body: &BodyLinks) -> Result<BodySkeleton, String> {
    use JointId as J;
    let mut c = Composer { body, camera: None, oldest: None };
    let mut joints_m = [Point3::origin(); JOINT_COUNT];
    let mut states = [TrackingState::Tracked; JOINT_COUNT];
    let tracked = [
        (J::SpineBase, Link::Body),
        (J::SpineShoulder, Link::Torso),
        (J::Neck, Link::RHead),
        (J::ShoulderLeft, Link::LShoulder),
        (J::ElbowLeft, Link::LElbow),
        (J::WristLeft, Link::LWrist),
        (J::ShoulderRight, Link::RShoulder),
        (J::ElbowRight, Link::RElbow),
        (J::WristRight, Link::RWrist),
        (J::HipLeft, Link::LHip),
        (J::KneeLeft, Link::LKnee),
        (J::AnkleLeft, Link::LAnkle),
        (J::HipRight, Link::RHip),
        (J::KneeRight, Link::RKnee),
        (J::AnkleRight, Link::RAnkle),
    ];
    for (joint, link) in tracked {
        joints_m[joint.index()] = c.point(link)?;
    }
    // The head sphere's centre: human_description hangs `head` from
    // `p_head` at (r/2, 0, r) and centres the sphere at (-r/2, 0, 0) in it.
    let head = body.edges[Link::Head.index()];
    joints_m[J::Head.index()] = match head.map(|e| e.parent) {
        Some(Parent::Link(Link::PHead)) => {
            let up = head.map_or(0.0, |e| e.parent_from_child.translation.vector.z);
            c.camera_from(Link::Head)?;
            c.camera_from(Link::PHead)? * Point3::new(0.0, 0.0, up)
        }
        _ => c.point(Link::Head)?,
    };
    // The joints placed from others read only the links' joints.
    let from_links = joints_m;
    let p = |j: J| from_links[j.index()];
    let mut inferred = |j: J, at: Point3<f64>, state: TrackingState| {
        joints_m[j.index()] = at;
        states[j.index()] = state;
    };
    let spine_mid = nalgebra::center(&p(J::SpineBase), &p(J::SpineShoulder));
    inferred(J::SpineMid, spine_mid, TrackingState::Inferred);
    for (elbow, wrist, hand, tip, thumb) in [
        (J::ElbowLeft, J::WristLeft, J::HandLeft, J::HandTipLeft, J::ThumbLeft),
        (J::ElbowRight, J::WristRight, J::HandRight, J::HandTipRight, J::ThumbRight),
    ] {
        let forearm = p(wrist) - p(elbow);
        inferred(hand, p(wrist) + forearm * (HAND_PER_FOREARM / 2.0), TrackingState::Inferred);
        inferred(tip, p(wrist) + forearm * HAND_PER_FOREARM, TrackingState::Inferred);
        inferred(thumb, p(wrist) + forearm * (HAND_PER_FOREARM / 2.0), TrackingState::NotTracked);
    }
    for (ankle, foot) in [(J::AnkleLeft, J::FootLeft), (J::AnkleRight, J::FootRight)] {
        inferred(foot, p(ankle), TrackingState::NotTracked);
    }
    // `body` hangs from a camera, and it is a `/tf` link: both are set.
    let (Some(camera), Some((oldest_stamp, oldest_received))) = (c.camera, c.oldest) else {
        return Err(format!("body '{}' hangs from no camera", body.id));
    };
    Ok(BodySkeleton { camera, joints_m, states, oldest_stamp, oldest_received })
}

/// The skeleton of the tracked body `id`, or why there is none.
pub fn skeleton(bodies: &HriBodies, id: &str) -> Result<BodySkeleton, String> {
    let body = bodies.bodies.iter().find(|b| b.id == id).ok_or_else(|| format!("body '{id}' is unknown"))?;
    skeleton_of(body)
}

/// Follows the operator among the tracked bodies, one per camera, by id.
#[derive(Debug, Clone)]
pub struct HriOperator {
    world_from_cameras: Vec<Isometry3<f64>>,
    workstation: Point3<f64>,
    followed: Vec<Option<String>>,
    /// Why the operator's last frame was dropped, per camera (logged on change).
    problems: Vec<Option<String>>,
    seen: Option<u64>,
}

impl HriOperator {
    /// A follower for cameras at `world_from_cameras`, choosing new
    /// operators nearest `workstation` (world frame).
    pub fn new(world_from_cameras: Vec<Isometry3<f64>>, workstation: Point3<f64>) -> Self {
        let n = world_from_cameras.len();
        Self { world_from_cameras, workstation, followed: vec![None; n], problems: vec![None; n], seen: None }
    }

    /// The body followed as the operator on `camera`.
    pub fn followed(&self, camera: usize) -> Option<&str> {
        self.followed.get(camera).and_then(|f| f.as_deref())
    }

    /// Why the operator's last frame on `camera` was dropped, if it was.
    pub fn problem(&self, camera: usize) -> Option<&str> {
        self.problems.get(camera).and_then(|p| p.as_deref())
    }

    /// When `bodies` changed since the last call, appends to `out` the
    /// operator's frame of each camera that sees a tracked body, its time
    /// `time_of(oldest stamp, earliest arrival)` of the `/tf` links it is
    /// made of (so that a link that stops coming ages the whole frame).
    /// The operator is the body it followed while its id is tracked on
    /// that camera; otherwise the tracked body whose `body_<id>` is nearest
    /// the workstation, followed from when every tracked body has its
    /// `body_<id>` (until then chosen anew each time). A frame with a link missing is dropped, and the
    /// reason logged when it changes.
    pub fn frames(&mut self, bodies: &HriBodies, time_of: impl Fn(Time, Instant) -> f64, out: &mut Vec<SkeletonFrame>) {
        if self.seen == Some(bodies.version()) {
            return;
        }
        self.seen = Some(bodies.version());
        // Every listed body's frames come on their own: until each has been
        // placed, the nearest one so far is not yet followed (a bystander
        // whose frames came first must not keep the operator's place).
        let all_placed = (0..bodies.bodies.len()).all(|k| !bodies.bodies[k].tracked || bodies.placed(k).is_some());
        for camera in 0..self.world_from_cameras.len() {
            let on_camera = |k: &usize| bodies.placed(*k).is_some_and(|(c, _)| c == camera);
            let kept = self.followed[camera]
                .as_deref()
                .and_then(|id| (0..bodies.bodies.len()).filter(on_camera).find(|&k| bodies.bodies[k].id == id));
            let operator = kept.or_else(|| {
                let world_from_camera = self.world_from_cameras[camera];
                let distance = |k: &usize| {
                    let p = world_from_camera * bodies.placed(*k).map_or(Point3::origin(), |(_, p)| p);
                    (p.x - self.workstation.x).hypot(p.y - self.workstation.y)
                };
                let nearest =
                    (0..bodies.bodies.len()).filter(on_camera).min_by(|a, b| distance(a).total_cmp(&distance(b)));
                self.followed[camera] = nearest.filter(|_| all_placed).map(|k| bodies.bodies[k].id.clone());
                nearest
            });
            let Some(k) = operator else { continue };
            match skeleton_of(&bodies.bodies[k]) {
                Ok(s) => {
                    self.problems[camera] = None;
                    let mut frame = SkeletonFrame::empty(time_of(s.oldest_stamp, s.oldest_received), camera as u32);
                    frame.joints = s.joints_m;
                    frame.states = s.states;
                    out.push(frame);
                }
                Err(why) => {
                    if self.problems[camera].as_deref() != Some(why.as_str()) {
                        eprintln!("recell-ros: dropped the operator's frame on camera {camera}: {why}");
                        self.problems[camera] = Some(why);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
