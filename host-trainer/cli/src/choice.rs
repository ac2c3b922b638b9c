//! Library enums on the command line: their kebab-case names as clap's possible values (each
//! variant's doc comment as its help), parsed by the enum's own `FromStr`. The libraries stay
//! free of clap; the names are the ones the mission file and the JSON reports use.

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

#[cfg(test)]
mod tests {
    use super::*;
    use ckmfly_route::plan::Method;

    #[test]
    fn parses_kebab_names_and_lists_every_variant() {
        let cmd = clap::Command::new("t").arg(
            clap::Arg::new("m")
                .long("m")
                .value_parser(choice::<Method>()),
        );
        let m = cmd
            .clone()
            .try_get_matches_from(["t", "--m", "distance-only"])
            .unwrap();
        assert_eq!(m.get_one::<Method>("m"), Some(&Method::DistanceOnly));
        let err = cmd
            .try_get_matches_from(["t", "--m", "nope"])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("gat-three-opt") && err.contains("ils"),
            "{err}"
        );
    }
}
