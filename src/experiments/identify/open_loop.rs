//! A candidate parameter set's response to a recording: the recorded duties replayed open
//! loop through the simulated plant (`sim::PlantSim`: RK4 at the scenario's plant rate, the
//! motor lag, the pitch stop, and for simulated sessions the scenario's disturbances and the
//! live pushes and holds), from the recorded start state. The duty of row k acts from tick k
//! to tick k + 1, and the angle of row k is the state at tick k, as in the loop (SPEC §2 and
//! §3 through `model::Model`).
//!
//! Why open loop and not the closed loop re-run: the recorded duties are what the motors were
//! given, so the replay needs neither the estimator nor the IMU noise of the run (which a
//! re-run could not reproduce on the rig), and a feedback loop would hide exactly the model
//! errors the fit looks for (docs/identification.md).
//!
//! Must not: read files, add noise, or run a controller.

use super::recording::{LiveEvent, Recording, RecordingSource};
use super::IdentifyError;
use crate::model::{ParamSet, PlantState};
use crate::propulsion::PerMotor;
use crate::scenario::Scenario;
use crate::sim::PlantSim;

/// The plant's angles (θ, ψ) [rad] at every row of `rec` under `params`.
pub fn simulate(rec: &Recording, params: &ParamSet) -> Result<Vec<[f64; 2]>, IdentifyError> {
    let mut sc: Scenario = rec.scenario.clone();
    sc.params = params.clone();
    if rec.source == RecordingSource::Hardware {
        sc.file.disturbance.clear();
    }
    let plant_hz = sc.file.rates.plant_hz;
    let mut plant = PlantSim::new(&sc);
    let motor_rad_s = if rec.motors_at_rest {
        PerMotor::splat(0.0)
    } else {
        plant.model().propulsion.steady_speeds_rad_s(&rec.duties[0])
    };
    plant.start_from(PlantState {
        body: rec.x0,
        motor_rad_s,
    });
    let n = rec.len();
    let mut out = Vec::with_capacity(n);
    let mut live = rec.live.iter().peekable();
    for k in 0..n {
        while let Some(e) = live.next_if(|e| e.row() <= k) {
            match *e {
                LiveEvent::Push {
                    axis,
                    torque_nm,
                    duration_s,
                    ..
                } => plant.push(axis, torque_nm, duration_s),
                LiveEvent::Hold {
                    axis, angle_rad, ..
                } => plant.hold(axis, angle_rad),
                LiveEvent::Release { .. } => plant.release(),
            }
        }
        plant.apply_hold();
        let x = plant.state();
        if !x.is_finite() {
            return Err(IdentifyError::Simulation {
                session: rec.name.clone(),
                reason: format!("the state became non-finite at t = {} s", rec.t_s[k]),
            });
        }
        out.push([x.theta_rad, x.psi_rad]);
        if k + 1 < n {
            plant.set_duties(&rec.duties[k]);
            let steps = ((rec.t_s[k + 1] - rec.t_s[k]) * plant_hz).round().max(1.0) as u64;
            for _ in 0..steps {
                plant.step();
            }
        }
    }
    Ok(out)
}
