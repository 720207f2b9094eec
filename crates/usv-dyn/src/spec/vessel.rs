//! The `[vessel]` section: [`VesselSpec`].

use crate::vessel::{CoriolisForm, VesselParams};

/// The vessel: all coefficients, and the Coriolis form.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct VesselSpec {
    /// The coefficients, validated by [`Vessel::with_coriolis`](crate::vessel::Vessel::with_coriolis).
    pub params: VesselParams,
    /// The Coriolis form (absent in a file: [`CoriolisForm::SkewSymmetric`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub coriolis: CoriolisForm,
}
