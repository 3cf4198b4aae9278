//! faer against nalgebra on the dense linear algebra an MPC would need if it were condensed:
//! the prediction matrix Γ (x = Γu + …) of the MPC's linearized stages, the condensed Hessian
//! `H = Γᵀ Q Γ + R` and its Cholesky factorization, N = 20 (Γ is 120 × 60). The shipped MPC is
//! sparse (no condensing; Clarabel factorizes the KKT system itself) — this bench answers whether
//! condensing with either library would pay, and which library to condense with
//! (docs/mpc.md). `cargo bench --bench mpc_linalg`.
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::Path;

use attendant_control::pushing::PushingControllerConfig;
use attendant_model::wheelchair::{WheelchairConfig, WheelchairModel, WheelchairSpeed};
use attendant_problems::mpc::{Mpc, MpcConfig, PredictionState, SteeringLimits};
use attendant_problems::pushing::{PushingConfig, PushingFormulation, PushingInput};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, SMatrix};

const NX: usize = 6;
const NU: usize = 3;

/// The stage matrices `x_{k+1} = A_k x_k + B_k u_k + c_k` read off the MPC's equality rows
/// (`E x_{k+1} + F x_k + G u_k = b`, E invertible: identity plus the force coupling).
fn stages(n: usize) -> Vec<(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let chair = WheelchairModel::new(
        WheelchairConfig::load(&root.join("config/wheelchair/occupied.toml")).expect("chair"),
        9.81,
    )
    .expect("model");
    // the shipped MPC configuration, on the robot numbers of the other benches
    let shipped: PushingControllerConfig = attendant_experiments::scenario::load_pushing_config(
        root,
        &root.join("config/controller/pushing_mpc.toml"),
    )
    .expect("cfg");
    let cfg = PushingConfig {
        robot_mass_kg: 64.86,
        com_distance_m: 0.7025,
        handle_height_above_ball_m: 0.809,
        gravity_m_s2: 9.81,
        impedance_stiffness_n_per_m: [600.0, 600.0],
        tuning: shipped.tuning,
    };
    let mc = MpcConfig {
        horizon_steps: n,
        ..shipped.mpc.expect("[mpc]").problem
    };
    let steer = SteeringLimits {
        beta_limit_rad: shipped.steering.beta_limit_deg.to_radians(),
        beta_rate_limit_rad_s: shipped.steering.beta_rate_limit_rad_s,
    };
    let mut mpc = Mpc::new(cfg, mc, steer, 0.01).expect("mpc");
    let g = chair.config().geometry;
    mpc.update(&PushingInput {
        params: chair.parameters(),
        rear_track_m: g.rear_track_m,
        handle_offset_m: g.handle_offset_m,
        speed_des: WheelchairSpeed {
            forward_m_s: 0.2,
            yaw_rate_rad_s: 0.1,
        },
        accel_des: [0.0; 2],
        beta_rad: 0.1,
        lean_prev_rad: [0.01, 0.0],
        dt_s: 0.01,
        prediction: PredictionState {
            speed: [0.2, 0.1],
            lean_state: [0.01, 0.0, 0.0, 0.0],
            speed_goal: [0.3, 0.1],
            speed_rate: [0.0, 0.0],
            accel_offset: [0.0; 2],
        },
    })
    .expect("update");
    let qp = mpc.data();
    (0..n)
        .map(|k| {
            let (mut e, mut f, mut gm) = (
                SMatrix::<f64, NX, NX>::zeros(),
                SMatrix::<f64, NX, NX>::zeros(),
                SMatrix::<f64, NX, NU>::zeros(),
            );
            for i in 0..NX {
                let r = 6 * k + i;
                for j in 0..NX {
                    e[(i, j)] = qp.a.get(r, mpc.state(k + 1, j));
                    if k > 0 {
                        f[(i, j)] = qp.a.get(r, mpc.state(k, j));
                    }
                }
                for j in 0..NU {
                    gm[(i, j)] = qp.a.get(r, mpc.input(k, j));
                }
            }
            let ei = e.try_inverse().expect("E");
            (-ei * f, -ei * gm)
        })
        .collect()
}

fn condense_nalgebra(
    st: &[(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)],
    q: &[f64],
    r: &[f64],
) -> DMatrix<f64> {
    let n = st.len();
    let mut gamma = DMatrix::<f64>::zeros(NX * n, NU * n);
    for j in 0..n {
        let mut blk = DMatrix::from_column_slice(NX, NU, st[j].1.as_slice());
        gamma.view_mut((NX * j, NU * j), (NX, NU)).copy_from(&blk);
        for i in j + 1..n {
            blk = DMatrix::from_column_slice(NX, NX, st[i].0.as_slice()) * &blk;
            gamma.view_mut((NX * i, NU * j), (NX, NU)).copy_from(&blk);
        }
    }
    let mut qg = gamma.clone();
    for (i, w) in q.iter().enumerate() {
        qg.row_mut(i).scale_mut(*w);
    }
    let mut h = gamma.transpose() * qg;
    for (i, w) in r.iter().enumerate() {
        h[(i, i)] += w;
    }
    h.cholesky().expect("SPD").unpack()
}

fn condense_faer(
    st: &[(SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)],
    q: &[f64],
    r: &[f64],
) -> faer::Mat<f64> {
    let n = st.len();
    let a: Vec<faer::Mat<f64>> = st
        .iter()
        .map(|(a, _)| faer::Mat::from_fn(NX, NX, |i, j| a[(i, j)]))
        .collect();
    let mut gamma = faer::Mat::<f64>::zeros(NX * n, NU * n);
    for j in 0..n {
        let mut blk = faer::Mat::from_fn(NX, NU, |i, c| st[j].1[(i, c)]);
        gamma
            .as_mut()
            .submatrix_mut(NX * j, NU * j, NX, NU)
            .copy_from(&blk);
        for i in j + 1..n {
            blk = &a[i] * &blk;
            gamma
                .as_mut()
                .submatrix_mut(NX * i, NU * j, NX, NU)
                .copy_from(&blk);
        }
    }
    let qg = faer::Mat::from_fn(NX * n, NU * n, |i, j| q[i] * gamma[(i, j)]);
    let mut h = gamma.transpose() * &qg;
    for (i, w) in r.iter().enumerate() {
        h[(i, i)] += w;
    }
    let llt = h.llt(faer::Side::Lower).expect("SPD");
    llt.L().to_owned()
}

fn linalg(c: &mut Criterion) {
    let n = 20;
    let st = stages(n);
    let q: Vec<f64> = (0..NX * n)
        .map(|i| if i % NX < 2 { 300.0 } else { 1.0 })
        .collect();
    let r: Vec<f64> = (0..NU * n).map(|_| 1e4).collect();
    // the two agree
    let ln = condense_nalgebra(&st, &q, &r);
    let lf = condense_faer(&st, &q, &r);
    let mut worst = 0.0_f64;
    for i in 0..NU * n {
        for j in 0..=i {
            worst = worst.max((ln[(i, j)] - lf[(i, j)]).abs() / ln[(i, i)].abs());
        }
    }
    println!(
        "condensed Cholesky factor: nalgebra vs faer, largest relative difference {worst:.2e}"
    );
    assert!(worst < 1e-9, "{worst}");
    c.bench_function("condense_and_factor_nalgebra_n20", |b| {
        b.iter(|| black_box(condense_nalgebra(&st, &q, &r)))
    });
    c.bench_function("condense_and_factor_faer_n20", |b| {
        b.iter(|| black_box(condense_faer(&st, &q, &r)))
    });
}

criterion_group!(benches, linalg);
criterion_main!(benches);
