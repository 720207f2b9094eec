//! A plant you step yourself: a zig-zag manoeuvre (±20° yaw-moment switching on the heading),
//! applied open loop to the published CyberShip II model in a light current, printed as CSV.
//! `cargo run --release --example open_loop > zigzag.csv`
use usv_dyn::nalgebra::Vector3;
use usv_dyn::prelude::*;

fn main() -> usv_dyn::Result<()> {
    let vessel = Vessel::new(VesselParams::cybership2_skjetne2004())?;
    let sea = SeaDisturbance {
        current: Some(Current::new([0.0, 0.05], 0.0, 1.0)?),
        ..Default::default()
    };
    let model = PlantModel::new(vessel, Saturation::new(Vector3::new(2.0, 1.0, 1.5))?, sea);
    let mut plant = Plant::new(model, Vector3::zeros(), Vector3::new(0.3, 0.0, 0.0), 0.0)?;
    let (dt, limit) = (0.01, 20f64.to_radians());
    let mut moment = 0.5;
    println!("t,x,y,psi,u,v,r,tau_x,tau_y,tau_n");
    for k in 0..6000 {
        let psi = plant.eta()[2];
        if psi > limit {
            moment = -0.5;
        } else if psi < -limit {
            moment = 0.5;
        }
        plant.step(&Vector3::new(1.0, 0.0, moment), dt)?;
        if k % 50 == 0 {
            let (s, tau) = (plant.state(), plant.tau_sat());
            println!(
                "{:.2},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{},{},{}",
                plant.t(),
                s[0],
                s[1],
                s[2],
                s[3],
                s[4],
                s[5],
                tau[0],
                tau[1],
                tau[2]
            );
        }
    }
    Ok(())
}
