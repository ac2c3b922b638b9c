//! Library enums on the command line: their kebab-case names as clap's possible values (each
//! variant's doc comment as its help), parsed by the enum's own `FromStr`. The libraries stay
//! free of clap; the names are the ones the mission file and the JSON reports use. Tested
//! through the binary (`tests/outside_the_repository.rs`).

use std::str::FromStr;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use strum::{EnumMessage, VariantArray};

/// A value parser for the enum `T`.
pub fn choice<T>() -> impl TypedValueParser<Value = T>
where
    T: VariantArray + EnumMessage + AsRef<str> + FromStr + Clone + Send + Sync + 'static,
    <T as FromStr>::Err: std::error::Error + Send + Sync + 'static,
{
    let values = T::VARIANTS.iter().map(|v| {
        let name: &'static str = v.as_ref();
        let help = v.get_documentation().unwrap_or_default();
        PossibleValue::new(name).help(help.trim())
    });
    PossibleValuesParser::new(values).try_map(|name: String| name.parse::<T>())
}
