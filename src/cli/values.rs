//! Command-line values of the library's named types. The library crates know no clap:
//! each parser offers a type's names (`name()`) and maps the one given back
//! (`from_name()`), so `--help` lists them and a wrong one is refused with the list.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use grapple::identify::Preset;
use grapple::sim::noise::{NoiseChannel, NoiseLevel};

/// `--preset`: `grapple` or `paper` (docs/design.md section 13).
pub fn preset() -> impl TypedValueParser<Value = Preset> {
    PossibleValuesParser::new(Preset::ALL.map(Preset::name))
        .map(|name| Preset::from_name(&name).unwrap_or(Preset::Grapple))
}

/// `--noise`: `none`, `paper`, `A`, `B` or `C`, any case (docs/design.md section 16).
pub fn noise() -> impl TypedValueParser<Value = NoiseLevel> {
    PossibleValuesParser::new(NoiseLevel::ALL.map(NoiseLevel::name))
        .map(|name| NoiseLevel::from_name(&name).unwrap_or(NoiseLevel::None))
}

/// `--noise-channels`: one of the simulator's noisy channels by its name.
pub fn noise_channel() -> impl TypedValueParser<Value = NoiseChannel> {
    PossibleValuesParser::new(NoiseChannel::ALL.map(NoiseChannel::name))
        .map(|name| NoiseChannel::from_name(&name).unwrap_or(NoiseChannel::BaseAttitude))
}
