//! The library in twenty lines: the reachable and full-orientation volumes of the paper's arm,
//! then the CKPI of every lock angle of its elbow (J4).
//!
//! `cargo run --release -p kinfault --example workspace_and_sweep`

use kinfault::criterion::Criterion;
use kinfault::settings::Settings;
use kinfault::JointNumber;

fn main() -> kinfault::Result<()> {
    let arm = kinfault::model::preset("ssrms-5m")?;
    let settings = Settings { samples: 20_000, step: 15f64.to_radians(), ..Default::default() };
    settings.validate()?;
    let healthy = settings.evaluate(&arm, &arm.physical_limits(), &Criterion::CKPI);
    println!("W_P = {:.0} m³, W_OF = {:.0} m³", healthy.reachable_volume_m3, healthy.full_orientation_volume_m3);
    let sweep = settings.sweep(&arm, &arm.physical_limits(), JointNumber(4), &Criterion::CKPI)?;
    let ckpi = sweep.ckpi(settings.ckpi_definition());
    for (angle, ci) in sweep.angles.iter().zip(&ckpi.normalized) {
        println!("J4 locked at {:>6.1}°: m·CI = {ci:.3}", angle.to_degrees());
    }
    Ok(())
}
