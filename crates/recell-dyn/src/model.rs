//! The planar dynamics of a differential-drive base with four caster wheels
//! (section 3.3): wheel kinematics, slips, tyre forces, caster swivel,
//! normal loads, DC motors with cascaded PI loops and the Newton–Euler
//! equations, plus the arm's wrench on the base (section 3.5.1).
//!
//! Frames: world X, Y with the base's heading ψ; body frame at the centre G,
//! x forward, y left, z up. Wheels as in the dissertation: 1 front-left
//! caster (hinge O₁ at (a, b)), 2 front-right (a, −b), 3 left drive wheel
//! (0, b_d), 4 right drive wheel (0, −b_d), 5 rear-left caster (−a, b),
//! 6 rear-right (−a, −b). A caster's wheel centre C_i trails its hinge by
//! b_c: C_i = O_i − b_c (cos δ_i, sin δ_i), δ_i its angle to the body x axis.
//!
//! Two fast subsystems are reduced to their quasi-static limit (singular
//! perturbation), which keeps the remaining equations non-stiff so a fixed
//! RK4 step of about 1 ms is accurate (see [`crate::sim`]):
//!
//! - the current loop: the armature time constant under the loop,
//!   L/(R + K_p) ≈ 0.14 ms for Table 3.5, is far below the mechanical ones,
//!   so `L di/dt = 0`: i = (K_p i_set + I_c − k_c θ̇_m)/(R + K_p), with the
//!   loop's integral state I_c (gain K_i,i) kept as a slow state;
//! - the caster swivel: with the wheels of Table 3.5 (density 100 kg/m³) the
//!   swivel inertia I_O is ~1e-4 kg·m² and its mode is faster than 1 kHz, so
//!   eq. 3.30 becomes `c φ̇_i + F_μ,i b_c = 0`, solved for the swivel rate.
//!
//! The caster wheels roll freely (their spin is quasi-static too): their
//! longitudinal force is the axle's viscous friction plus an optional
//! rolling resistance (a dragging caster).

use nalgebra::{Matrix3, SVector, Vector3};
use recell_core::planar::PlanarTwist;

use crate::DynError;
use crate::friction::{aligning_torque, lateral_force, longitudinal_force, slip_angle, slip_ratio};
use crate::params::BaseParams;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.80665;

/// Number of state variables.
pub const STATE_LEN: usize = 16;

/// The state vector; see [`idx`] for the layout.
pub type State = SVector<f64, STATE_LEN>;

/// Indices into [`State`].
pub mod idx {
    /// World x of G, m.
    pub const X: usize = 0;
    /// World y of G, m.
    pub const Y: usize = 1;
    /// Heading ψ, rad.
    pub const PSI: usize = 2;
    /// Forward velocity of G in the body frame, m/s.
    pub const U: usize = 3;
    /// Lateral velocity of G in the body frame, m/s.
    pub const V: usize = 4;
    /// Yaw rate ψ̇, rad/s.
    pub const R: usize = 5;
    /// Wheel speeds of the left (3) and right (4) driving wheels, rad/s.
    pub const WHEEL: [usize; 2] = [6, 7];
    /// Velocity-loop integral states (A), left and right.
    pub const VEL_INT: [usize; 2] = [8, 9];
    /// Current-loop integral states (V), left and right.
    pub const CUR_INT: [usize; 2] = [10, 11];
    /// Caster angles δ₁, δ₂, δ₅, δ₆ relative to the body x axis, rad.
    pub const CASTER: [usize; 4] = [12, 13, 14, 15];
}

/// What an arm does to the base, in body axes: its wrench at the mount
/// point T computed with the base held still (gravity and the arm's own
/// motion), and its mass properties, through which the base's acceleration
/// loads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmLoad {
    /// Force of the arm on the base, N (its weight is −m g along z).
    pub force_n: Vector3<f64>,
    /// Moment of the arm on the base about the mount point T, N·m.
    pub torque_nm: Vector3<f64>,
    /// Mass of the moving links, kg.
    pub mass_kg: f64,
    /// Centre of mass of the arm relative to G (x, y) and above the floor (z), m.
    pub com_m: Vector3<f64>,
    /// Yaw inertia of the arm about the vertical through G, kg·m².
    pub yaw_inertia_kgm2: f64,
}

impl ArmLoad {
    /// No arm.
    pub const NONE: ArmLoad = ArmLoad {
        force_n: Vector3::new(0.0, 0.0, 0.0),
        torque_nm: Vector3::new(0.0, 0.0, 0.0),
        mass_kg: 0.0,
        com_m: Vector3::new(0.0, 0.0, 0.0),
        yaw_inertia_kgm2: 0.0,
    };

    /// Linear interpolation between two loads.
    pub fn lerp(&self, other: &ArmLoad, s: f64) -> ArmLoad {
        let l = |a: f64, b: f64| a + (b - a) * s;
        ArmLoad {
            force_n: self.force_n.lerp(&other.force_n, s),
            torque_nm: self.torque_nm.lerp(&other.torque_nm, s),
            mass_kg: l(self.mass_kg, other.mass_kg),
            com_m: self.com_m.lerp(&other.com_m, s),
            yaw_inertia_kgm2: l(self.yaw_inertia_kgm2, other.yaw_inertia_kgm2),
        }
    }
}

/// Quantities computed along with the state derivative, for output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// Normal loads of wheels 1–6, N (negative means the wheel would lift).
    pub normal_n: [f64; 6],
    /// Slip ratios of the driving wheels 3 and 4.
    pub slip_ratio: [f64; 2],
    /// Slip angles of wheels 1–6, rad.
    pub slip_angle: [f64; 6],
    /// Motor currents of wheels 3 and 4, A.
    pub current_a: [f64; 2],
    /// Armature voltages of wheels 3 and 4, V.
    pub voltage_v: [f64; 2],
    /// Longitudinal tyre forces of wheels 3 and 4, N.
    pub drive_force_n: [f64; 2],
    /// Swivel rates δ̇ of casters 1, 2, 5, 6, rad/s.
    pub caster_rate: [f64; 4],
    /// Body-frame acceleration of G (x, y), m/s², and yaw acceleration, rad/s².
    pub accel: [f64; 3],
}

/// Constant quantities derived from the parameters.
#[derive(Debug, Clone, PartialEq)]
struct Derived {
    hinge: [[f64; 2]; 4],
    drive_y: [f64; 2],
    wheel_inertia: f64,
}

/// The model: parameters and their derived constants. Cheap to rebuild.
#[derive(Debug, Clone, PartialEq)]
pub struct BaseModel {
    params: BaseParams,
    derived: Derived,
}

/// Contact-point x and y of every wheel (1–6) in the body frame.
pub fn contact_points(params: &BaseParams, caster_angles: &[f64; 4]) -> [[f64; 2]; 6] {
    let g = &params.geometry;
    let (a, b, bd, bc) = (0.5 * g.caster_wheelbase_m, 0.5 * g.caster_track_m, 0.5 * g.drive_track_m, g.caster_offset_m);
    let hinge = [[a, b], [a, -b], [-a, b], [-a, -b]];
    let c = |k: usize| {
        let (s, co) = caster_angles[k].sin_cos();
        [hinge[k][0] - bc * co, hinge[k][1] - bc * s]
    };
    [c(0), c(1), [0.0, bd], [0.0, -bd], c(2), c(3)]
}

/// Normal loads of wheels 1–6 (section 3.3.5 with the arm of eq. 3.45–3.50,
/// re-derived): vertical equilibrium, pitch and roll moments about the floor
/// point under G (where the tyre forces have no moment) with the d'Alembert
/// forces of the body (at height h) and of the arm (at its centre of mass),
/// the arm's wrench at the mount T (height H), and the closure assumptions
/// F₃ + F₄ = F₁ + F₂ + F₅ + F₆, F₁ = F₂, F₅ = F₆ (eq. 3.34–3.35):
///
/// ```text
/// Σ F_N      = m g − R_z
/// Σ x_C F_N  = −h m a_x + H R_x − x_T R_z + M_R,y + z_a D_x
/// Σ y_C F_N  = −h m a_y + H R_y − y_T R_z − M_R,x + z_a D_y
/// ```
///
/// with D = −m_arm a_arm the arm's d'Alembert force. `accel` is the body
/// acceleration (a_x, a_y, ψ̈) and `yaw_rate` ψ̇.
pub fn normal_loads(
    params: &BaseParams,
    caster_angles: &[f64; 4],
    accel: [f64; 3],
    yaw_rate: f64,
    arm: &ArmLoad,
) -> [f64; 6] {
    let g = &params.geometry;
    let m = params.mass.body_kg;
    let h = g.com_height_m;
    let (ax, ay, rdot) = (accel[0], accel[1], accel[2]);
    let c = arm.com_m;
    let r2 = yaw_rate * yaw_rate;
    let dx = -arm.mass_kg * (ax - rdot * c.y - r2 * c.x);
    let dy = -arm.mass_kg * (ay + rdot * c.x - r2 * c.y);
    let (rf, rm) = (arm.force_n, arm.torque_nm);
    let (xt, yt, ht) = (params.mount.x_m, params.mount.y_m, params.mount.height_m);
    let weight = m * GRAVITY - rf.z;
    let pitch = -h * m * ax + ht * rf.x - xt * rf.z + rm.y + c.z * dx;
    let roll = -h * m * ay + ht * rf.y - yt * rf.z - rm.x + c.z * dy;
    let p = contact_points(params, caster_angles);
    // Casters: P on each front one, Q on each rear one, P + Q = W/4.
    let front_x = p[0][0] + p[1][0];
    let rear_x = p[4][0] + p[5][0];
    let q = (0.25 * weight * front_x - pitch) / (front_x - rear_x);
    let pf = 0.25 * weight - q;
    // Driving wheels carry half the load; their difference balances roll.
    let caster_roll = pf * (p[0][1] + p[1][1]) + q * (p[4][1] + p[5][1]);
    let diff = (roll - caster_roll) / p[2][1];
    let left = 0.5 * (0.5 * weight + diff);
    let right = 0.5 * (0.5 * weight - diff);
    [pf, pf, left, right, q, q]
}

/// Forces of one pass over the wheels.
struct WheelForces {
    force: [f64; 2],
    moment: f64,
    drive_force: [f64; 2],
    caster_rate: [f64; 4],
    slip_ratio: [f64; 2],
    slip_angle: [f64; 6],
}

impl BaseModel {
    /// The model of a validated parameter set.
    pub fn new(params: BaseParams) -> Result<Self, DynError> {
        params.validate()?;
        let g = &params.geometry;
        let (a, b, bd) = (0.5 * g.caster_wheelbase_m, 0.5 * g.caster_track_m, 0.5 * g.drive_track_m);
        let wheel_mass = params.mass.wheel_density_kgm3
            * std::f64::consts::PI
            * g.drive_wheel_radius_m.powi(2)
            * g.drive_wheel_width_m;
        let rotor_inertia = 0.5 * params.drive.rotor_mass_kg * (0.5 * params.drive.rotor_diameter_m).powi(2);
        let wheel_inertia =
            0.5 * wheel_mass * g.drive_wheel_radius_m.powi(2) + params.drive.gear_ratio.powi(2) * rotor_inertia;
        Ok(Self {
            derived: Derived { hinge: [[a, b], [a, -b], [-a, b], [-a, -b]], drive_y: [bd, -bd], wheel_inertia },
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &BaseParams {
        &self.params
    }

    /// Inertia of a driving wheel with its rotor reflected through the
    /// gearbox (I_wheel + N² I_rotor), kg·m².
    pub fn wheel_inertia(&self) -> f64 {
        self.derived.wheel_inertia
    }

    /// At rest at pose (x, y, ψ), casters trailing straight behind.
    pub fn initial_state(&self, x: f64, y: f64, psi: f64) -> State {
        let mut s = State::zeros();
        s[idx::X] = x;
        s[idx::Y] = y;
        s[idx::PSI] = psi;
        s
    }

    /// Wheel speeds (left, right) in rad/s that realise body speed `v` and
    /// yaw rate `omega` without slip: the inverse of the differential-drive
    /// Jacobian (eq. 3.1–3.3 with the errata: track 2 b_d throughout and the
    /// factor ½ in the forward speed).
    pub fn wheel_speeds(&self, v: f64, omega: f64) -> [f64; 2] {
        let r = self.params.geometry.drive_wheel_radius_m;
        let bd = self.derived.drive_y[0];
        [(v - omega * bd) / r, (v + omega * bd) / r]
    }

    /// Body speed and yaw rate from wheel speeds (left, right): v = r(θ̇_r +
    /// θ̇_l)/2, ω = r(θ̇_r − θ̇_l)/(2 b_d).
    pub fn body_velocity(&self, wheels: [f64; 2]) -> (f64, f64) {
        let r = self.params.geometry.drive_wheel_radius_m;
        let bd = self.derived.drive_y[0];
        (0.5 * r * (wheels[0] + wheels[1]), r * (wheels[1] - wheels[0]) / (2.0 * bd))
    }

    /// Motor current, voltage and the two integral-state rates of one wheel's
    /// cascaded loops (velocity PI → current set point → current PI →
    /// armature voltage), with the current loop in its quasi-static limit,
    /// output limits and conditional-integration anti-windup.
    fn drive_loops(&self, wheel_speed_set: f64, wheel_speed: f64, vel_int: f64, cur_int: f64) -> [f64; 4] {
        let d = &self.params.drive;
        let (vl, cl) = (&self.params.velocity_loop, &self.params.current_loop);
        let n = d.gear_ratio;
        let motor_speed = n * wheel_speed;
        let error = n * wheel_speed_set - motor_speed;
        let command = vl.kp * error + vel_int;
        let i_set = command.clamp(-d.current_limit_a, d.current_limit_a);
        let vel_int_rate =
            if (command > d.current_limit_a && error > 0.0) || (command < -d.current_limit_a && error < 0.0) {
                0.0
            } else {
                vl.ki * error
            };
        let back_emf = d.torque_constant_nm_per_a * motor_speed;
        let mut current = (cl.kp * i_set + cur_int - back_emf) / (d.resistance_ohm + cl.kp);
        let mut voltage = cl.kp * (i_set - current) + cur_int;
        let mut saturated = false;
        if voltage.abs() > d.bus_voltage_v {
            voltage = d.bus_voltage_v.copysign(voltage);
            current = (voltage - back_emf) / d.resistance_ohm;
            saturated = true;
        }
        let cur_error = i_set - current;
        let cur_int_rate = if saturated && cur_error * voltage > 0.0 { 0.0 } else { cl.ki * cur_error };
        [current, voltage, vel_int_rate, cur_int_rate]
    }

    /// Forces of all six wheels on the body for given normal loads.
    fn wheel_forces(&self, state: &State, loads: &[f64; 6]) -> WheelForces {
        let p = &self.params;
        let fr = &p.friction;
        let vreg = fr.regularisation_speed_m_s;
        let (u, v, r) = (state[idx::U], state[idx::V], state[idx::R]);
        let mut out = WheelForces {
            force: [0.0; 2],
            moment: 0.0,
            drive_force: [0.0; 2],
            caster_rate: [0.0; 4],
            slip_ratio: [0.0; 2],
            slip_angle: [0.0; 6],
        };
        // Driving wheels (eq. 3.12): hub velocity (u − ψ̇ y, v).
        let rd = p.geometry.drive_wheel_radius_m;
        for k in 0..2 {
            let load = loads[2 + k].max(0.0);
            let y = self.derived.drive_y[k];
            let v_lambda = u - r * y;
            let sigma = slip_ratio(state[idx::WHEEL[k]] * rd, v_lambda, vreg);
            let alpha = slip_angle(v_lambda, v, vreg);
            let f_lambda = longitudinal_force(fr, sigma, load);
            let f_mu = -lateral_force(fr, alpha, load);
            out.force[0] += f_lambda;
            out.force[1] += f_mu;
            out.moment += -y * f_lambda + aligning_torque(fr, alpha, load);
            out.drive_force[k] = f_lambda;
            out.slip_ratio[k] = sigma;
            out.slip_angle[2 + k] = alpha;
        }
        // Casters (eq. 3.20–3.30, with δ̇ in the relative velocity).
        let bc = p.geometry.caster_offset_m;
        let c = p.casters.swivel_damping_nms;
        let rc = p.geometry.caster_wheel_radius_m;
        for k in 0..4 {
            let load = loads[[0, 1, 4, 5][k]].max(0.0);
            let (s, co) = state[idx::CASTER[k]].sin_cos();
            let xc = self.derived.hinge[k][0] - bc * co;
            let yc = self.derived.hinge[k][1] - bc * s;
            let (vx0, vy0) = (u - r * yc, v + r * xc);
            let v_lambda = vx0 * co + vy0 * s;
            let v_mu0 = -vx0 * s + vy0 * co;
            let v_mu = solve_caster_lateral(fr, load, bc, c, r, v_lambda, v_mu0);
            let alpha = slip_angle(v_lambda, v_mu, vreg);
            let f_mu = -lateral_force(fr, alpha, load);
            let f_lambda = -p.casters.wheel_damping_nms * v_lambda / (rc * rc)
                - p.casters.rolling_resistance[k] * load * v_lambda / v_lambda.abs().max(vreg);
            let fx = f_lambda * co - f_mu * s;
            let fy = f_lambda * s + f_mu * co;
            out.force[0] += fx;
            out.force[1] += fy;
            out.moment += xc * fy - yc * fx;
            out.caster_rate[k] = (v_mu0 - v_mu) / bc;
            out.slip_angle[[0, 1, 4, 5][k]] = alpha;
        }
        out
    }

    /// The state derivative under the set velocity and the arm's load, and
    /// the diagnostics at this state. The normal loads depend on the
    /// accelerations they help produce; two passes (loads from the
    /// kinematic guess a = (0, u ψ̇, 0), then from the first pass's result)
    /// resolve that loop. Allocates nothing.
    pub fn derivative(&self, state: &State, set: PlanarTwist, arm: &ArmLoad, diag: &mut Diagnostics) -> State {
        let p = &self.params;
        let (u, v, r, psi) = (state[idx::U], state[idx::V], state[idx::R], state[idx::PSI]);
        let mut d = State::zeros();
        let (s, c) = psi.sin_cos();
        d[idx::X] = u * c - v * s;
        d[idx::Y] = u * s + v * c;
        d[idx::PSI] = r;

        // Motors and their loops do not depend on the loads.
        let set_speeds = self.wheel_speeds(set.v_m_s, set.omega_rad_s);
        let mut torque = [0.0; 2];
        for k in 0..2 {
            let [current, voltage, vel_rate, cur_rate] =
                self.drive_loops(set_speeds[k], state[idx::WHEEL[k]], state[idx::VEL_INT[k]], state[idx::CUR_INT[k]]);
            torque[k] = p.drive.gear_ratio * p.drive.torque_constant_nm_per_a * current;
            d[idx::VEL_INT[k]] = vel_rate;
            d[idx::CUR_INT[k]] = cur_rate;
            diag.current_a[k] = current;
            diag.voltage_v[k] = voltage;
        }

        // Newton–Euler of base + arm (body frame, reference point G):
        // [M 0 −m_a c_y; 0 M m_a c_x; −m_a c_y m_a c_x I_G] [a_x a_y ψ̈]ᵀ
        //   = [ΣF_x + R_x + m_a ψ̇² c_x, ΣF_y + R_y + m_a ψ̇² c_y, ΣM + M_Rz + (T × R)_z]ᵀ
        let total_mass = p.mass.body_kg + arm.mass_kg;
        let (cx, cy) = (arm.com_m.x, arm.com_m.y);
        let yaw_inertia = p.mass.yaw_inertia_kgm2 + arm.yaw_inertia_kgm2;
        let ma = arm.mass_kg;
        let mass_matrix =
            Matrix3::new(total_mass, 0.0, -ma * cy, 0.0, total_mass, ma * cx, -ma * cy, ma * cx, yaw_inertia);
        let arm_moment = arm.torque_nm.z + p.mount.x_m * arm.force_n.y - p.mount.y_m * arm.force_n.x;
        let casters = [state[idx::CASTER[0]], state[idx::CASTER[1]], state[idx::CASTER[2]], state[idx::CASTER[3]]];
        let mut accel = [0.0, u * r, 0.0];
        let mut loads = [0.0; 6];
        let mut forces = None;
        for _ in 0..2 {
            loads = normal_loads(p, &casters, accel, r, arm);
            let wf = self.wheel_forces(state, &loads);
            let rhs = Vector3::new(
                wf.force[0] + arm.force_n.x + ma * r * r * cx,
                wf.force[1] + arm.force_n.y + ma * r * r * cy,
                wf.moment + arm_moment,
            );
            let sol = if ma == 0.0 {
                Vector3::new(rhs.x / total_mass, rhs.y / total_mass, rhs.z / yaw_inertia)
            } else {
                solve3(&mass_matrix, &rhs)
            };
            accel = [sol.x, sol.y, sol.z];
            forces = Some(wf);
        }
        let wf = forces.expect("two passes ran");
        d[idx::U] = accel[0] + v * r;
        d[idx::V] = accel[1] - u * r;
        d[idx::R] = accel[2];
        let rd = p.geometry.drive_wheel_radius_m;
        for k in 0..2 {
            let w = state[idx::WHEEL[k]];
            d[idx::WHEEL[k]] =
                (torque[k] - wf.drive_force[k] * rd - p.drive.wheel_damping_nms * w) / self.derived.wheel_inertia;
        }
        for k in 0..4 {
            d[idx::CASTER[k]] = wf.caster_rate[k];
        }
        diag.normal_n = loads;
        diag.slip_ratio = wf.slip_ratio;
        diag.slip_angle = wf.slip_angle;
        diag.drive_force_n = wf.drive_force;
        diag.caster_rate = wf.caster_rate;
        diag.accel = accel;
        d
    }
}

/// Solves a symmetric positive definite 3×3 system by Cramer's rule.
fn solve3(m: &Matrix3<f64>, b: &Vector3<f64>) -> Vector3<f64> {
    let det = m.determinant();
    let col = |k: usize| {
        let mut mk = *m;
        mk.set_column(k, b);
        mk.determinant() / det
    };
    Vector3::new(col(0), col(1), col(2))
}

/// The lateral velocity V_μ of a massless caster's wheel centre (in the
/// wheel frame) that satisfies the quasi-static swivel balance
/// `c φ̇ = b_c F_μ(α)` (eq. 3.30 with I_O → 0), where φ̇ = ψ̇ + δ̇ and
/// δ̇ = (V_μ0 − V_μ)/b_c. Written as
/// `b_c F(α(V_μ)) + (c/b_c) V_μ = c ψ̇ + (c/b_c) V_μ0`; the left side rises
/// monotonically up to the peak slip angle a₁, where a safeguarded Newton
/// iteration finds the root; beyond the peak (a dragging or jammed caster)
/// bisection on the sliding branch.
fn solve_caster_lateral(
    fr: &crate::params::Friction,
    load: f64,
    bc: f64,
    c: f64,
    yaw_rate: f64,
    v_lambda: f64,
    v_mu0: f64,
) -> f64 {
    let k = c / bc;
    let target = c * yaw_rate + k * v_mu0;
    if target == 0.0 {
        return 0.0;
    }
    let peak = fr.lateral_ratio * fr.f_a * load;
    if peak <= 0.0 {
        return if k > 0.0 { target / k } else { v_mu0 };
    }
    let sign = target.signum();
    let goal = target.abs();
    let vreg = fr.regularisation_speed_m_s;
    let vl = v_lambda.abs();
    let residual = |vm: f64| bc * lateral_force(fr, slip_angle(v_lambda, vm, vreg), load) + k * vm - goal;
    let v1 = (vl * fr.a1.tan()).max(vreg * fr.a1.sin());
    let solution = if residual(v1) >= 0.0 {
        // Linear branch: F = peak α / a₁.
        let slope = peak / fr.a1;
        let (mut lo, mut hi) = (0.0, v1);
        let mut x = goal / (bc * slope / vl.max(vreg) + k);
        if !(x > lo && x < hi) {
            x = 0.5 * (lo + hi);
        }
        for _ in 0..40 {
            let g = residual(x);
            if g.abs() <= 1e-13 * (1.0 + goal) {
                break;
            }
            if g > 0.0 {
                hi = x;
            } else {
                lo = x;
            }
            let speed = vl.hypot(x);
            let dalpha =
                if speed >= vreg { vl / (speed * speed) } else { 1.0 / (vreg * vreg - x * x).max(1e-300).sqrt() };
            let dg = bc * slope * dalpha + k;
            let next = x - g / dg;
            x = if dg > 0.0 && next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        }
        x
    } else {
        // Beyond the peak: the force is at least the smaller of the peak
        // and sliding levels, so the root lies below this bound.
        let floor = peak.min(fr.lateral_ratio * fr.f * load);
        let mut hi = ((goal - bc * floor) / k).max(v1) * 1.000001 + 1e-12;
        let mut lo = v1;
        while residual(hi) < 0.0 {
            hi *= 2.0;
        }
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if residual(mid) > 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
            if hi - lo <= 1e-13 * (1.0 + hi) {
                break;
            }
        }
        0.5 * (lo + hi)
    };
    sign * solution
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mir() -> BaseModel {
        BaseModel::new(BaseParams::bundled("mir250").unwrap()).unwrap()
    }

    #[test]
    fn wheel_jacobian_round_trip() {
        let m = mir();
        for (v, w) in [(1.0, 0.0), (0.0, 1.0), (0.7, -0.4)] {
            let wheels = m.wheel_speeds(v, w);
            let (v2, w2) = m.body_velocity(wheels);
            assert!((v - v2).abs() < 1e-12 && (w - w2).abs() < 1e-12);
        }
        // Pure rotation: the wheels turn in opposite directions at ω b_d / r.
        let w = m.wheel_speeds(0.0, 1.0);
        assert!((w[1] - 0.205 / 0.1).abs() < 1e-12 && (w[0] + w[1]).abs() < 1e-12);
    }

    #[test]
    fn loads_at_rest_sum_to_weight() {
        let m = mir();
        let p = m.params();
        let loads = normal_loads(p, &[0.0; 4], [0.0; 3], 0.0, &ArmLoad::NONE);
        let w = p.mass.body_kg * GRAVITY;
        assert!((loads.iter().sum::<f64>() - w).abs() < 1e-9);
        assert!((loads[2] + loads[3] - 0.5 * w).abs() < 1e-9);
        assert!((loads[2] - loads[3]).abs() < 1e-9);
        assert!((loads[0] - loads[1]).abs() < 1e-9 && (loads[4] - loads[5]).abs() < 1e-9);
        // The casters trail their hinges by b_c, so the front contacts are
        // nearer G than the rear ones: at rest the front carries more and the
        // pitch moment about G vanishes.
        let pts = contact_points(p, &[0.0; 4]);
        let pitch: f64 = (0..6).map(|i| pts[i][0] * loads[i]).sum();
        assert!(pitch.abs() < 1e-9 && loads[0] > loads[4]);
    }

    #[test]
    fn loads_shift_under_acceleration() {
        let m = mir();
        let p = m.params();
        let w = p.mass.body_kg * GRAVITY;
        let h = p.geometry.com_height_m;
        let mass = p.mass.body_kg;
        let casters = [0.1, -0.2, 0.3, 0.05];
        let pts = contact_points(p, &casters);
        for accel in [[1.0, 0.0, 0.0], [-0.8, 0.0, 0.0], [0.0, 0.9, 0.0], [0.5, -0.6, 0.0]] {
            let loads = normal_loads(p, &casters, accel, 0.0, &ArmLoad::NONE);
            assert!((loads.iter().sum::<f64>() - w).abs() < 1e-9);
            let sx: f64 = (0..6).map(|i| pts[i][0] * loads[i]).sum();
            let sy: f64 = (0..6).map(|i| pts[i][1] * loads[i]).sum();
            assert!((sx + h * mass * accel[0]).abs() < 1e-9, "pitch balance");
            assert!((sy + h * mass * accel[1]).abs() < 1e-9, "roll balance");
        }
        // Forward acceleration loads the rear casters; a turn to the left
        // (lateral acceleration +y) loads the right wheel.
        let rest = normal_loads(p, &[0.0; 4], [0.0; 3], 0.0, &ArmLoad::NONE);
        let fwd = normal_loads(p, &[0.0; 4], [1.0, 0.0, 0.0], 0.0, &ArmLoad::NONE);
        assert!(fwd[4] > rest[4] && fwd[0] < rest[0]);
        let left = normal_loads(p, &[0.0; 4], [0.0, 1.0, 0.0], 0.0, &ArmLoad::NONE);
        assert!(left[3] > left[2]);
    }

    #[test]
    fn arm_weight_adds_to_loads_and_its_moment_shifts_them() {
        let m = mir();
        let p = m.params();
        let arm = ArmLoad {
            force_n: Vector3::new(0.0, 0.0, -200.0),
            torque_nm: Vector3::new(0.0, 40.0, 0.0),
            mass_kg: 0.0,
            com_m: Vector3::zeros(),
            yaw_inertia_kgm2: 0.0,
        };
        let loads = normal_loads(p, &[0.0; 4], [0.0; 3], 0.0, &arm);
        assert!((loads.iter().sum::<f64>() - (p.mass.body_kg * GRAVITY + 200.0)).abs() < 1e-9);
        // A weight ahead of the mount (moment +40 N·m about y) loads the front.
        let rest = normal_loads(p, &[0.0; 4], [0.0; 3], 0.0, &ArmLoad { torque_nm: Vector3::zeros(), ..arm });
        assert!(loads[0] > rest[0] && loads[4] < rest[4]);
    }

    /// The yaw moment of every wheel re-derived from the geometry (erratum of
    /// eq. 3.41/3.44): M = x_C F_y − y_C F_x at C_i = O_i − b_c (cos δ, sin δ).
    /// Expanded per wheel this is the corrected (3.41); the printed first
    /// caster term `F_x,1 (a − b_c cos δ₁)` must be `F_y,1 (a − b_c cos δ₁)`,
    /// and caster 2's lever arm for F_x is (b + b_c sin δ₂).
    #[test]
    fn yaw_moments_match_corrected_3_41() {
        let m = mir();
        let p = m.params();
        let g = &p.geometry;
        let (a, b, bd, bc) =
            (0.5 * g.caster_wheelbase_m, 0.5 * g.caster_track_m, 0.5 * g.drive_track_m, g.caster_offset_m);
        let d = [0.3, -0.5, 1.1, -2.0];
        let pts = contact_points(p, &d);
        let fx = [3.0, -2.0, 11.0, 7.0, 1.5, -4.0];
        let fy = [-1.0, 2.5, 0.7, -0.3, 5.0, 2.0];
        let from_geometry: f64 = (0..6).map(|i| pts[i][0] * fy[i] - pts[i][1] * fx[i]).sum();
        let (s1, c1, s2, c2, s5, c5, s6, c6) =
            (d[0].sin(), d[0].cos(), d[1].sin(), d[1].cos(), d[2].sin(), d[2].cos(), d[3].sin(), d[3].cos());
        let corrected = -fx[0] * (b - bc * s1) + fy[0] * (a - bc * c1) + fx[1] * (b + bc * s2) + fy[1] * (a - bc * c2)
            - fx[2] * bd
            + fx[3] * bd
            - fx[4] * (b - bc * s5)
            - fy[4] * (a + bc * c5)
            + fx[5] * (b + bc * s6)
            - fy[5] * (a + bc * c6);
        assert!((from_geometry - corrected).abs() < 1e-12);
        let as_printed = -fx[0] * (b - bc * s1) + fx[0] * (a - bc * c1) + fx[1] * (b - bc * s2) + fy[1] * (a - bc * c2)
            - fx[2] * bd
            + fx[3] * bd
            - fx[4] * (b - bc * s5)
            - fy[4] * (a + bc * c5)
            + fx[5] * (b + bc * s6)
            - fy[5] * (a + bc * c6);
        assert!((from_geometry - as_printed).abs() > 1e-3);
    }

    /// Eq. 3.24–3.27 with the erratum (δ̇ + ψ̇): the caster hub velocity from
    /// the rigid-body formula equals the expanded components.
    #[test]
    fn caster_hub_velocity_matches_corrected_3_24() {
        let m = mir();
        let p = m.params();
        let g = &p.geometry;
        let (a, b, bc) = (0.5 * g.caster_wheelbase_m, 0.5 * g.caster_track_m, g.caster_offset_m);
        let (u, v, r, delta, ddelta): (f64, f64, f64, f64, f64) = (0.8, -0.1, 0.6, 0.4, -1.3);
        // Caster 1: V_C = V_G + ψ̇ × (O − G) + (ψ̇ + δ̇) × (C − O).
        let vx = u - r * b + (ddelta + r) * bc * delta.sin();
        let vy = v + r * a - (ddelta + r) * bc * delta.cos();
        // The model's form: V0 at C with ψ̇ only, then −δ̇ b_c along μ.
        let pts = contact_points(p, &[delta, 0.0, 0.0, 0.0]);
        let (xc, yc) = (pts[0][0], pts[0][1]);
        let (vx0, vy0) = (u - r * yc, v + r * xc);
        let (s, c) = delta.sin_cos();
        let v_mu = -vx0 * s + vy0 * c - ddelta * bc;
        let v_lambda = vx0 * c + vy0 * s;
        assert!((v_lambda - (vx * c + vy * s)).abs() < 1e-12);
        assert!((v_mu - (-vx * s + vy * c)).abs() < 1e-12);
    }

    #[test]
    fn caster_solve_balances_swivel_moment() {
        let fr = BaseParams::bundled("mir250").unwrap().friction;
        for (c, r, vl, vm0, load) in
            [(0.01, 0.3, 1.0, 0.05, 100.0), (0.5, -0.2, 0.02, -0.3, 80.0), (50.0, 0.0, 1.0, 0.4, 100.0)]
        {
            let bc = 0.035;
            let vm = solve_caster_lateral(&fr, load, bc, c, r, vl, vm0);
            let alpha = slip_angle(vl, vm, fr.regularisation_speed_m_s);
            let phidot = r + (vm0 - vm) / bc;
            let balance = c * phidot - bc * lateral_force(&fr, alpha, load);
            assert!(balance.abs() < 1e-8 * (1.0 + c), "c {c}: residual {balance}");
        }
    }
}
