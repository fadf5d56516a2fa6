//! Construction of the FCM backend: the grid rule on the paper's lattice box, settings
//! that round-trip through RON with unknown fields rejected, errors that name the
//! offending value, the report that `wormsim check` prints, and the load checks of `apply`.

use wormsim::Vec3;
use wormsim::mobility::{Loads, Mobility, MobilityError, Motion};
use wormsim::systems::hydro::fcm::{Fcm, FcmError, FcmSettings, is_fft_friendly, sigma_dipole};

/// Workers the backends' grid passes are split for (the results do not depend on it).
const THREADS: usize = 1;

/// 15 beads a = 1 and 9 pillars R = 5.84 in the box 3q x 3q x 2.08 R, q = 0.47 * 33.
fn lattice() -> ([f64; 3], Vec<f64>) {
    let q = 0.47 * 33.0;
    let radii = (0..24).map(|i| if i < 15 { 1.0 } else { 5.84 }).collect();
    ([3.0 * q, 3.0 * q, 2.08 * 5.84], radii)
}

#[test]
fn lattice_grid_follows_the_spacing_rule() {
    let (lengths, radii) = lattice();
    let fcm = Fcm::new(&FcmSettings::default(), 1.0, lengths, &radii, THREADS).expect("setup");
    let report = fcm.report();
    println!("{report}");
    assert_eq!(report.cells, [160, 160, 45]);
    let max_dx = 2.0 / 3.0 * sigma_dipole(1.0);
    for (d, &length) in lengths.iter().enumerate() {
        assert!(report.spacing[d] <= max_dx);
        assert!(is_fft_friendly(report.cells[d]));
        assert!((report.spacing[d] * report.cells[d] as f64 - length).abs() < 1e-12);
        // The next smaller FFT-friendly size breaks the rule: the grid is the coarsest.
        let fewer = (1..report.cells[d])
            .rev()
            .find(|&n| is_fft_friendly(n))
            .unwrap_or(1);
        assert!(
            length / fewer as f64 > max_dx,
            "{fewer} cells would do on axis {d}"
        );
    }
    assert_eq!(report.radii.len(), 2);
    assert_eq!(report.radii[0].count, 15);
    assert!(report.radii[0].fourier_modes.is_none(), "beads on the grid");
    assert!(
        report.radii[1].fourier_modes.is_some(),
        "pillars in Fourier space"
    );
    let text = report.to_string();
    assert!(text.contains("160 x 160 x 45"));
    assert!(text.contains("radius 5.84"));
}

#[test]
fn settings_round_trip_and_reject_unknown_fields() {
    let settings = FcmSettings {
        stresslets: true,
        cells: Some([32, 48, 20]),
        ..FcmSettings::default()
    };
    let text = ron::to_string(&settings).expect("serialise");
    let back: FcmSettings = ron::from_str(&text).expect("parse");
    assert_eq!(back, settings);
    let partial: FcmSettings = ron::from_str("(stresslets: true)").expect("defaults fill the rest");
    assert_eq!(
        partial,
        FcmSettings {
            stresslets: true,
            ..FcmSettings::default()
        }
    );
    assert!(ron::from_str::<FcmSettings>("(stresslet: true)").is_err());
}

#[test]
fn errors_name_the_offending_value() {
    let ok = FcmSettings::default();
    let build = |s: &FcmSettings, eta: f64, l: [f64; 3], radii: &[f64]| {
        Fcm::new(s, eta, l, radii, THREADS).err()
    };
    assert_eq!(
        build(&ok, -1.0, [10.0; 3], &[1.0]),
        Some(FcmError::Viscosity(-1.0))
    );
    assert_eq!(
        build(&ok, 1.0, [10.0, 0.0, 10.0], &[1.0]),
        Some(FcmError::BoxLength {
            axis: 1,
            length: 0.0
        })
    );
    assert_eq!(build(&ok, 1.0, [10.0; 3], &[]), Some(FcmError::NoParticles));
    assert_eq!(
        build(&ok, 1.0, [10.0; 3], &[1.0, f64::NAN]).map(|e| e.to_string().contains("particle 1")),
        Some(true)
    );
    let bad = FcmSettings {
        gaussian_tolerance: 2.0,
        ..ok.clone()
    };
    assert_eq!(
        build(&bad, 1.0, [10.0; 3], &[1.0]),
        Some(FcmError::GaussianTolerance(2.0))
    );
    let bad = FcmSettings {
        cells: Some([16, 1, 16]),
        ..ok.clone()
    };
    assert_eq!(
        build(&bad, 1.0, [10.0; 3], &[1.0]),
        Some(FcmError::Cells([16, 1, 16]))
    );
    let bad = FcmSettings {
        grid_spacing_factor: 0.0,
        ..ok.clone()
    };
    assert!(
        build(&bad, 1.0, [10.0; 3], &[1.0])
            .is_some_and(|e| e.to_string().contains("grid_spacing_factor"))
    );
}

#[test]
fn apply_checks_loads_and_follows_new_radii() {
    let mut fcm = Fcm::new(
        &FcmSettings::default(),
        1.0,
        [10.0; 3],
        &[1.0, 1.0],
        THREADS,
    )
    .expect("setup");
    let positions = [Vec3::new(1.0, 1.0, 1.0), Vec3::new(5.0, 5.0, 5.0)];
    let forces = [Vec3::x(), Vec3::zeros()];
    let torques = [Vec3::zeros(); 2];
    let mut motion = Motion::default();
    let short = Loads {
        positions: &positions,
        radii: &[1.0, 1.0],
        forces: &forces[..1],
        torques: &torques,
    };
    assert!(matches!(
        fcm.apply(&short, &mut motion),
        Err(MobilityError::LengthMismatch { .. })
    ));
    let bad = Loads {
        positions: &positions,
        radii: &[1.0, -1.0],
        forces: &forces,
        torques: &torques,
    };
    assert!(matches!(
        fcm.apply(&bad, &mut motion),
        Err(MobilityError::NonFinite { particle: 1, .. })
    ));
    // A larger radius than the grid was built for is resolved and reported.
    let grown = Loads {
        positions: &positions,
        radii: &[1.0, 2.0],
        forces: &forces,
        torques: &torques,
    };
    fcm.apply(&grown, &mut motion).expect("solve");
    assert_eq!(fcm.report().radii.len(), 2);
    assert_eq!(motion.velocities.len(), 2);
}
