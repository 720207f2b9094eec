//! CyberShip II's actuators: two aft propellers with a rudder behind each, and a bow tunnel
//! thruster. Every number and where it comes from:
//!
//! | quantity | value | source |
//! |---|---|---|
//! | propeller positions `(x, y)` | `(-0.499, -0.078)`, `(-0.499, 0.078)` m | Skjetne, Smogeli, Fossen (2004), as in TUD_RL `FossenCS2.py` and colav-simulator `models.py` (origin at CO) |
//! | rudder positions | `(-0.549, -0.078)`, `(-0.549, 0.078)` m | same |
//! | bow thruster position | `(0.466, 0)` m | same |
//! | propeller `T_nn+`, `T_nu+` | `3.65034e-3`, `1.52468e-4` | Skjetne et al. (2004) |
//! | propeller `T_nn-`, `T_nu-` | `5.10256e-3`, `4.55822e-2` | same |
//! | bow thruster `T_nn` | `1.56822e-4` | same |
//! | rudder `L_d+`, `L_dd+` (`u_r >= 0`) | `6.43306`, `5.83594` | same |
//! | rudder `L_d-`, `L_dd-` (`u_r < 0`) | `3.19573`, `2.34356` | same |
//! | slipstream `k_u`, propeller diameter `D` | `0.5`, `60 mm` | TUD_RL (`D` from Lindegaard's PhD thesis) |
//! | water density `rho` | `1014 kg/m^3` | TUD_RL (colav-simulator uses 1000: a 1.4 % difference in the slipstream term) |
//! | propeller `n_max` | `2000 rpm` (33.3 rev/s): `+4.06 N` / `-5.67 N` at rest | TUD_RL (2000 rpm), colav-simulator (33 rev/s); no data sheet |
//! | rudder `delta_max` | `35 deg` | TUD_RL and colav-simulator. The allocator stops at the lift maximum `L_d+/(2 L_dd+) = 31.6 deg` |
//! | shaft time constant | `0.25 s` | colav-simulator's "assumed" value |
//! | bow thruster `n_max` | `6000 rpm` (100 rev/s): `1.57 N` | **our choice**, below |
//! | rudder rate | `20 deg/s`, servo time constant `0.05 s` | **our choice**, below |
//!
//! **Bow thruster speed.** At the propellers' 2000 rpm the bow thruster would give 0.17 N, too
//! little to matter. Small tunnel thrusters are driven by DC motors several times faster than a
//! main shaft. We take 6000 rpm (1.57 N), the figure that makes the set's envelope at rest agree
//! with the generalised box the colav-simulator uses for CS2: `Y = 2 x 1.25 N` (the two rudders
//! at full slipstream, 2000 rpm, 31.6 deg) `+ 1.57 N = 4.07 N` against its `|Y| <= 4 N`, and its
//! yaw moment `0.466 x 1.57 = 0.73 N m` with the rudders' `2 x 0.549 x 1.25 = 1.37 N m` and
//! the propellers' differential `0.078 x (4.06 + 5.67) = 0.76 N m` gives about its `2.5 N m`. A
//! named field ([`super::TunnelThruster::n_max`]): change it if you know better.
//!
//! **Rudder rate.** No figure is published. The IMO steering-gear minimum (35 deg to 30 deg on
//! the other side in 28 s, 2.3 deg/s), Froude-scaled to the 1:70 model (time by `sqrt(70)`), is
//! 19.4 deg/s; we round to 20 deg/s. Model servos are faster: raise
//! [`super::Rudder::rate_max`] for them.
//!
//! **Yaw arm of the rudders.** `N = x F_y - y F_x` about CO, and the lift acts along `+y` at
//! `x_r = -0.549 m` (aft): `N = -0.549 L`. TUD_RL has `-0.549`; the colav-simulator's `+0.549`
//! with the same `Y = +L` row would mean a starboard force at the stern turns the bow to
//! starboard, which it does not.

use super::{Actuators, LiftBranch, Propeller, Rudder, ThrustBranch, TunnelThruster};

/// rev/s per rpm.
pub const RPS_PER_RPM: f64 = 1.0 / 60.0;

/// One CyberShip II main propeller at `y` (m).
pub fn propeller(y: f64) -> Propeller {
    Propeller {
        position: [-0.499, y],
        forward: ThrustBranch {
            t_nn: 3.65034e-3,
            t_nu: 1.52468e-4,
        },
        reverse: ThrustBranch {
            t_nn: 5.10256e-3,
            t_nu: 4.55822e-2,
        },
        diameter: 0.060,
        n_max: 2000.0 * RPS_PER_RPM,
        time_constant: 0.25,
        rate_max: f64::INFINITY,
    }
}

/// One CyberShip II rudder at `y` (m), behind propeller `propeller`.
pub fn rudder(y: f64, propeller: usize) -> Rudder {
    Rudder {
        position: [-0.549, y],
        propeller,
        ahead: LiftBranch {
            l_d: 6.43306,
            l_dd: 5.83594,
        },
        astern: LiftBranch {
            l_d: 3.19573,
            l_dd: 2.34356,
        },
        k_u: 0.5,
        rho: 1014.0,
        delta_max: 35f64.to_radians(),
        rate_max: 20f64.to_radians(),
        time_constant: 0.05,
    }
}

/// The CyberShip II bow tunnel thruster.
pub fn bow_thruster() -> TunnelThruster {
    TunnelThruster {
        position: [0.466, 0.0],
        t_nn: 1.56822e-4,
        n_max: 6000.0 * RPS_PER_RPM,
        time_constant: 0.25,
        rate_max: f64::INFINITY,
    }
}

impl Actuators {
    /// CyberShip II: port and starboard propellers (`propellers[0]` at `y = -0.078`, port),
    /// a rudder behind each, and the bow thruster (module docs for every number).
    pub fn cybership2() -> Self {
        Actuators {
            propellers: vec![propeller(-0.078), propeller(0.078)],
            rudders: vec![rudder(-0.078, 0), rudder(0.078, 1)],
            tunnels: vec![bow_thruster()],
        }
    }

    /// CyberShip II without its bow thruster: underactuated in sway at rest.
    pub fn cybership2_no_bow_thruster() -> Self {
        let mut a = Self::cybership2();
        a.tunnels.clear();
        a
    }
}
