//! The controllers skyloop flies, by the names the command line, launch files, sweeps and
//! reports use. Each law declares its [`Law`] beside its code; [`ALL`] registers it. Adding a
//! law is its own file and one line here; nothing else names the laws.

use skyloop_types::{ConfigError, Controllers, Vehicle, check};

use crate::{AttitudeLaw, Controller};
use crate::{baselines, iibsmc, indi};

/// A controller by name: how to build its position and attitude laws from the gains.
pub struct Law {
    /// The name it is chosen by (`--controller`, `controller = ...`, `axes.controller`).
    pub name: &'static str,
    /// One line on what it is, for `--help` and docs.
    pub about: &'static str,
    /// Its laws with their gains from `[controllers]`, for `vehicle` (INDI models its rotors
    /// when the rotor profile is on).
    pub build: fn(&Controllers, &Vehicle) -> Controller,
}

/// Every law, in the order Table II and the suite report them.
pub static ALL: [&Law; 8] = [
    &iibsmc::LAW,
    &baselines::pid::LAW,
    &baselines::qism::LAW,
    &baselines::rabc::LAW,
    &baselines::geometric::LAW,
    &baselines::pid::EQUIVALENT,
    &indi::LAW,
    &iibsmc::FIXED,
];

/// The law called `name`, or an error naming the field and every law.
pub fn named(name: &str) -> Result<&'static Law, ConfigError> {
    check::named("controller", ALL, |l| l.name, name)
}

/// The paper's quaternion I&I attitude law (eqs 47–49), which every I&I-BSMC variant flies.
pub(crate) fn ii_attitude(gains: &Controllers) -> Box<dyn AttitudeLaw> {
    Box::new(crate::ii_attitude::IiAttitude::new(&gains.iibsmc.attitude))
}

impl Law {
    pub fn build(&self, gains: &Controllers, vehicle: &Vehicle) -> Controller {
        (self.build)(gains, vehicle)
    }
}

impl std::fmt::Display for Law {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

impl std::fmt::Debug for Law {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// Laws are told apart by name (ALL's test keeps names unique).
impl PartialEq for Law {
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
    }
}
impl Eq for Law {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found() {
        for l in ALL {
            assert_eq!(named(l.name).unwrap(), l);
            assert_eq!(ALL.iter().filter(|m| m.name == l.name).count(), 1, "{l}");
        }
    }

    #[test]
    fn an_unknown_law_lists_the_names() {
        let e = named("lqr").unwrap_err().to_string();
        assert!(
            e.contains("controller") && e.contains("iibsmc, pid, qism, rabc, geometric"),
            "{e}"
        );
    }
}
