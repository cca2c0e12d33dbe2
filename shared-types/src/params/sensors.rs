use std::marker::PhantomData;

use serde::{Deserialize, Serialize};

use super::{Validate, check};
use crate::ConfigError;

/// The sensor stage between the plant and the controllers. Off by default: the controllers
/// then fly on the rigid body's exact state, as in the paper, and every figure and hash of the
/// paper's scenario stays as it is. On, the plant measures with the preset's model (figures and
/// their sources: `docs/sensors.md`), the controllers fly on the measurement, and the log keeps
/// both it and the truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Sensors {
    /// `off`, `mocap` or `gnss-imu`.
    pub preset: SensorPreset,
    /// A motion-capture room (OptiTrack PrimeX 13 class) and the flight controller's IMU.
    pub mocap: SensorModel<Mocap>,
    /// RTK GNSS (u-blox ZED-F9P class), an IMU (TDK ICM-42688-P class) and an AHRS.
    pub gnss_imu: SensorModel<GnssImu>,
}

impl Default for Sensors {
    fn default() -> Self {
        Self {
            preset: SensorPreset::Off,
            mocap: SensorModel::default(),
            gnss_imu: SensorModel::default(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorPreset {
    Off,
    Mocap,
    GnssImu,
}

impl SensorPreset {
    pub const ALL: [SensorPreset; 3] = [Self::Off, Self::Mocap, Self::GnssImu];

    pub fn name(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Mocap => "mocap",
            Self::GnssImu => "gnss-imu",
        }
    }
}

impl std::str::FromStr for SensorPreset {
    type Err = ConfigError;
    fn from_str(s: &str) -> Result<Self, ConfigError> {
        check::named("sensors.preset", Self::ALL, Self::name, s)
    }
}

impl Sensors {
    /// Whether the stage is on: the plant publishes a measurement, and the controllers and the
    /// logger read it.
    pub fn on(&self) -> bool {
        self.preset != SensorPreset::Off
    }

    /// The model the plant measures with, `None` when the stage is off.
    pub fn model(&self) -> Option<SensorFigures> {
        match self.preset {
            SensorPreset::Off => None,
            SensorPreset::Mocap => Some(self.mocap.figures()),
            SensorPreset::GnssImu => Some(self.gnss_imu.figures()),
        }
    }

    /// The rates must fit the physics rate: a sensor cannot sample faster than the plant steps.
    pub fn check_rates(&self, path: &str, dt_s: f64) -> Result<(), ConfigError> {
        let most = 1.0 / dt_s;
        for (name, m) in [
            ("mocap", self.mocap.figures()),
            ("gnss_imu", self.gnss_imu.figures()),
        ] {
            let p = format!("{path}.{name}");
            check::in_range(&p, "fix_rate_hz", m.fix_rate_hz, 1e-3, most)?;
            check::in_range(&p, "attitude_rate_hz", m.attitude_rate_hz, 1e-3, most)?;
        }
        Ok(())
    }
}

/// One sensor model. Noise figures are 1σ per axis; densities are of white noise, so a sample
/// taken every `dt` has σ = density / √dt; biases start at a draw of their σ and random-walk.
/// The two presets share this layout and differ in their defaults (`P`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields, bound = "")]
pub struct SensorModel<P: Preset> {
    /// Gyroscope rate noise density, rad/s/√Hz.
    pub gyro_noise_density: f64,
    /// Gyroscope turn-on bias, rad/s.
    pub gyro_bias: f64,
    /// Gyroscope bias random walk, rad/s²/√Hz.
    pub gyro_bias_random_walk: f64,
    /// Accelerometer noise density, m/s²/√Hz.
    pub accel_noise_density: f64,
    /// Accelerometer turn-on bias, m/s².
    pub accel_bias: f64,
    /// Accelerometer bias random walk, m/s³/√Hz.
    pub accel_bias_random_walk: f64,
    /// Transport delay of the IMU and the attitude, s (rounded to whole ticks).
    pub imu_delay_s: f64,
    /// Rate of position and velocity fixes, Hz; held in between.
    pub fix_rate_hz: f64,
    /// Transport delay of a fix, s (rounded to whole ticks).
    pub fix_delay_s: f64,
    /// Position noise, horizontal and vertical, m.
    pub position_sigma_m: [f64; 2],
    /// Velocity noise, horizontal and vertical, m/s.
    pub velocity_sigma_mps: [f64; 2],
    /// Rate of attitude measurements, Hz; held in between.
    pub attitude_rate_hz: f64,
    /// Attitude error, tilt (about world x and y) and heading (about z), rad.
    pub attitude_sigma_rad: [f64; 2],
    /// Correlation time of the attitude error (first-order Gauss–Markov; 0: white), s.
    pub attitude_correlation_s: f64,
    #[serde(skip)]
    preset: PhantomData<P>,
}

/// What a sensor model is, whichever preset's defaults it came with.
pub type SensorFigures = SensorModel<Figures>;

/// The defaults of a sensor model.
pub trait Preset: Clone + std::fmt::Debug + PartialEq {
    fn defaults() -> SensorFigures;
}

impl<P: Preset> Default for SensorModel<P> {
    fn default() -> Self {
        P::defaults().with_preset()
    }
}

impl<P: Preset> SensorModel<P> {
    pub fn figures(&self) -> SensorFigures {
        self.clone().with_preset()
    }

    fn with_preset<Q: Preset>(self) -> SensorModel<Q> {
        SensorModel {
            gyro_noise_density: self.gyro_noise_density,
            gyro_bias: self.gyro_bias,
            gyro_bias_random_walk: self.gyro_bias_random_walk,
            accel_noise_density: self.accel_noise_density,
            accel_bias: self.accel_bias,
            accel_bias_random_walk: self.accel_bias_random_walk,
            imu_delay_s: self.imu_delay_s,
            fix_rate_hz: self.fix_rate_hz,
            fix_delay_s: self.fix_delay_s,
            position_sigma_m: self.position_sigma_m,
            velocity_sigma_mps: self.velocity_sigma_mps,
            attitude_rate_hz: self.attitude_rate_hz,
            attitude_sigma_rad: self.attitude_sigma_rad,
            attitude_correlation_s: self.attitude_correlation_s,
            preset: PhantomData,
        }
    }
}

/// No preset's defaults: the figures as the plant uses them.
#[derive(Debug, Clone, PartialEq)]
pub struct Figures;

impl Preset for Figures {
    fn defaults() -> SensorFigures {
        GnssImu::defaults()
    }
}

/// The IMU both presets fly with: TDK InvenSense ICM-42688-P (datasheet DS-000347): rate noise
/// 0.0028 °/s/√Hz, accelerometer noise 70 µg/√Hz, board-level turn-on tolerances ±0.5 °/s and
/// ±20 mg taken as 1σ. The datasheet gives no bias random walk; the ADIS16448 figures of
/// RotorS's IMU model (3.88e-5 rad/s²/√Hz, 6e-3 m/s³/√Hz; PX4's SITL uses them too) stand in.
fn imu() -> SensorFigures {
    const G: f64 = 9.80665;
    SensorModel {
        gyro_noise_density: 0.0028_f64.to_radians(),
        gyro_bias: 0.5_f64.to_radians(),
        gyro_bias_random_walk: 2.0 * 4.0 / 3600.0 * std::f64::consts::PI / 180.0,
        accel_noise_density: 70e-6 * G,
        accel_bias: 20e-3 * G,
        accel_bias_random_walk: 2.0 * 3.0e-3,
        imu_delay_s: 0.001,
        fix_rate_hz: 0.0,
        fix_delay_s: 0.0,
        position_sigma_m: [0.0; 2],
        velocity_sigma_mps: [0.0; 2],
        attitude_rate_hz: 0.0,
        attitude_sigma_rad: [0.0; 2],
        attitude_correlation_s: 0.0,
        preset: PhantomData,
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Mocap;

/// OptiTrack PrimeX 13 class: 240 Hz, ±0.3 mm, 4.17 ms camera latency at 240 Hz (OptiTrack's
/// latency measurements) and 1 ms for the software and network; the attitude of a marker
/// constellation 0.1 m across is good to 0.3 mm / 0.1 m. Velocity: the fixes differenced and
/// low-passed by the ground software (assumed 1 cm/s).
impl Preset for Mocap {
    fn defaults() -> SensorFigures {
        SensorModel {
            fix_rate_hz: 240.0,
            fix_delay_s: 0.005,
            position_sigma_m: [0.0003; 2],
            velocity_sigma_mps: [0.01; 2],
            attitude_rate_hz: 240.0,
            attitude_sigma_rad: [0.003; 2],
            attitude_correlation_s: 0.0,
            ..imu()
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct GnssImu;

/// u-blox ZED-F9P (UBX-21044850): RTK 0.01 m + 1 ppm CEP horizontal and 0.01 m + 1 ppm median
/// vertical (σ = CEP / 1.1774 and median / 0.6745), velocity 0.05 m/s, 7 Hz RTK on four
/// constellations. The datasheet gives no latency; PX4's EKF2_GPS_DELAY default of 110 ms stands
/// in. Attitude from an AHRS: 1° tilt and 2° heading RMS (VectorNav VN-100 class, dynamic),
/// correlated over 1 s (assumed).
impl Preset for GnssImu {
    fn defaults() -> SensorFigures {
        SensorModel {
            fix_rate_hz: 7.0,
            fix_delay_s: 0.11,
            position_sigma_m: [0.01 / 1.1774, 0.01 / 0.6745],
            velocity_sigma_mps: [0.05 / 1.1774, 0.05 / 0.6745],
            attitude_rate_hz: 1000.0,
            attitude_sigma_rad: [1.0_f64.to_radians(), 2.0_f64.to_radians()],
            attitude_correlation_s: 1.0,
            ..imu()
        }
    }
}

impl Validate for Sensors {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        self.mocap.validate(&format!("{path}.mocap"))?;
        self.gnss_imu.validate(&format!("{path}.gnss_imu"))
    }
}

impl<P: Preset> Validate for SensorModel<P> {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        for (name, v) in [
            ("gyro_noise_density", self.gyro_noise_density),
            ("gyro_bias", self.gyro_bias),
            ("gyro_bias_random_walk", self.gyro_bias_random_walk),
            ("accel_noise_density", self.accel_noise_density),
            ("accel_bias", self.accel_bias),
            ("accel_bias_random_walk", self.accel_bias_random_walk),
            ("attitude_correlation_s", self.attitude_correlation_s),
        ] {
            check::non_negative(path, name, v)?;
        }
        // A second of delay is beyond any sensor a controller could fly on.
        check::in_range(path, "imu_delay_s", self.imu_delay_s, 0.0, 1.0)?;
        check::in_range(path, "fix_delay_s", self.fix_delay_s, 0.0, 1.0)?;
        check::all_non_negative(path, "position_sigma_m", &self.position_sigma_m)?;
        check::all_non_negative(path, "velocity_sigma_mps", &self.velocity_sigma_mps)?;
        check::all_non_negative(path, "attitude_sigma_rad", &self.attitude_sigma_rad)
    }
}
