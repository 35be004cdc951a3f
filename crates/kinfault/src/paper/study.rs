//! Study files: what `kinfault paper` runs. The built-in default ([`Study::paper`]) is the
//! paper's Section IV; a study TOML (docs/MODELS.md §7, `examples/studies/`) names other
//! cases, scenario and analysis joint, so that the whole study runs on any redundant arm.
//! Angles in the file are degrees, as in scenario files; in [`Study`] they are radians.

use crate::ckpi::{CostTransform, Fluctuation};
use crate::criterion::{Criterion, Measure, Threshold};
use crate::error::{Error, Result};
use crate::model::{JointNumber, Model};
use crate::settings::{Mode, Task};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// At most this many artificial-limits cases: they are the paper's Figs. 4–8.
pub const MAX_LIMIT_CASES: usize = 5;

/// Where a locked joint of the scenario stops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LockAt {
    /// Its worst angle inside the artificial limits of the study's limits case with the
    /// scenario's criterion and mode (the paper's "J2 locks at −15°").
    Worst,
    /// This angle, radians.
    Angle(f64),
}

/// One failure of the study's coping scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StudyEvent {
    /// The joint locks.
    Locked {
        /// Chain number.
        joint: JointNumber,
        /// Where.
        at: LockAt,
    },
    /// The joint swings free and comes to rest at `stop` (radians).
    FreeSwinging {
        /// Chain number.
        joint: JointNumber,
        /// Where it stopped.
        stop: f64,
    },
}

/// The analyses of a study, without its sample settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Study {
    /// The arm the study file names (a preset or a path resolved against the file), if any.
    pub model: Option<String>,
    /// The artificial-limits cases, in figure order (Figs. 4, 5, …).
    pub limit_cases: Vec<Task>,
    /// The coping scenario's task (Fig. 9), also the failure-tolerance map's.
    pub scenario: Task,
    /// The scenario's failures, in order.
    pub events: Vec<StudyEvent>,
    /// The joint of the lock-angle analysis (Fig. 10).
    pub analysis_joint: JointNumber,
}

/// Sample and sweep settings a study file may set; unset ones keep the command's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StudySettings {
    /// N.
    pub samples: Option<usize>,
    /// Seed of the joint samples.
    pub seed: Option<u64>,
    /// Δq of the cases not judged by the CKPI, radians.
    pub step: Option<f64>,
    /// Δq of the CKPI cases, the scenario, the analysis and the map, radians.
    pub ckpi_step: Option<f64>,
    /// ν, radians.
    pub tolerance: Option<f64>,
    /// K_max.
    pub max_iterations: Option<usize>,
    /// Depth of the failure-tolerance map.
    pub tolerance_depth: Option<usize>,
    /// The CKPI's cost transform.
    pub cost_transform: Option<CostTransform>,
    /// The CKPI's fluctuation sub-indices.
    pub fluctuation: Option<Fluctuation>,
    /// W_OP's and W_OF's error bars at every lock angle of every sweep (not only Fig. 10's).
    pub orientation_error_bars: Option<bool>,
    /// `orientation_estimator`: W_OF's boundary decided by inverse kinematics (`"ik"`) or the
    /// forward samples' closing alone (`"closing"`).
    pub orientation_ik: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    model: Option<String>,
    samples: Option<usize>,
    seed: Option<u64>,
    step: Option<f64>,
    ckpi_step: Option<f64>,
    tolerance: Option<f64>,
    max_iterations: Option<usize>,
    tolerance_depth: Option<usize>,
    cost_transform: Option<String>,
    fluctuation: Option<String>,
    orientation_error_bars: Option<bool>,
    orientation_estimator: Option<String>,
    #[serde(default)]
    limits: Vec<RawTask>,
    scenario: Option<RawScenario>,
    analysis: Option<RawAnalysis>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    criterion: String,
    mode: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    criterion: String,
    mode: String,
    events: Vec<RawEvent>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEvent {
    kind: String,
    joint: usize,
    angle: Option<toml::Value>,
    stop: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAnalysis {
    joint: usize,
}

impl Study {
    /// The paper's Section IV: the four volume cases (Figs. 4–7) and the CKPI case (Fig. 8)
    /// of artificial limits, J2 locking at its worst angle inside the CKPI limits and then J6
    /// swinging free to 30° (Fig. 9), and J4's lock-angle analysis (Fig. 10).
    pub fn paper() -> Study {
        let task = |c: &str, mode| Task::new(Criterion::parse(c).expect("the paper's criteria parse"), mode);
        Study {
            model: None,
            limit_cases: vec![
                task("volume-ratio:0.4", Mode::Release),
                task("volume:1500", Mode::Release),
                task("volume-ratio:0.4", Mode::Maintain),
                task("volume:1500", Mode::Maintain),
                task("ckpi:0.006", Mode::Release),
            ],
            scenario: task("ckpi:0.006", Mode::Release),
            events: vec![
                StudyEvent::Locked { joint: JointNumber(2), at: LockAt::Worst },
                StudyEvent::FreeSwinging { joint: JointNumber(6), stop: 30f64.to_radians() },
            ],
            analysis_joint: JointNumber(4),
        }
    }

    /// Reads a study file; missing sections keep the paper's. Paths in it are relative to it.
    pub fn load(path: &Path) -> Result<(Study, StudySettings)> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::Io { path: path.to_path_buf(), source: e })?;
        Study::from_toml(&text, path)
    }

    /// Parses a study file's text (`path` names it in errors and anchors its model path).
    pub fn from_toml(text: &str, path: &Path) -> Result<(Study, StudySettings)> {
        let file = path.display().to_string();
        let raw: RawStudy = toml::from_str(text)
            .map_err(|e| Error::Parse { path: path.to_path_buf(), message: e.to_string().trim_end().replace('\n', " ") })?;
        let paper = Study::paper();
        let task = |ctx: &str, t: &RawTask| -> Result<Task> {
            let criterion = Criterion::parse(&t.criterion)
                .map_err(|e| Error::invalid(format!("{file}: {ctx}"), "criterion", &t.criterion, e.to_string()))?;
            let mode = Mode::parse(&t.mode)
                .map_err(|_| Error::invalid(format!("{file}: {ctx}"), "mode", &t.mode, "expected \"release\" or \"maintain\""))?;
            let task = Task::new(criterion, mode);
            task.validate().map_err(|e| e.in_context(format!("{file}: {ctx}")))?;
            Ok(task)
        };
        if raw.limits.len() > MAX_LIMIT_CASES {
            return Err(Error::invalid(
                &file,
                "limits",
                raw.limits.len(),
                format!("a study has at most {MAX_LIMIT_CASES} [[limits]] cases (the paper's Figs. 4–8)"),
            ));
        }
        let limit_cases = if raw.limits.is_empty() {
            paper.limit_cases
        } else {
            raw.limits.iter().enumerate().map(|(k, t)| task(&format!("limits[{}]", k + 1), t)).collect::<Result<_>>()?
        };
        let (scenario, events) = match &raw.scenario {
            None => (paper.scenario, paper.events),
            Some(s) => {
                let t = task("scenario", &RawTask { criterion: s.criterion.clone(), mode: s.mode.clone() })?;
                let events = s
                    .events
                    .iter()
                    .enumerate()
                    .map(|(k, e)| event(&format!("{file}: scenario.events[{}]", k + 1), e))
                    .collect::<Result<_>>()?;
                (t, events)
            }
        };
        let analysis_joint = raw.analysis.map_or(paper.analysis_joint, |a| JointNumber(a.joint));
        let degrees = |name: &str, v: Option<f64>| -> Result<Option<f64>> {
            match v {
                Some(d) if !d.is_finite() => Err(Error::invalid(&file, name, d, "must be a finite number of degrees")),
                v => Ok(v.map(f64::to_radians)),
            }
        };
        let settings = StudySettings {
            samples: raw.samples,
            seed: raw.seed,
            step: degrees("step", raw.step)?,
            ckpi_step: degrees("ckpi_step", raw.ckpi_step)?,
            tolerance: degrees("tolerance", raw.tolerance)?,
            max_iterations: raw.max_iterations,
            tolerance_depth: raw.tolerance_depth,
            cost_transform: raw.cost_transform.as_deref().map(CostTransform::parse).transpose().map_err(|e| e.in_context(&file))?,
            fluctuation: raw.fluctuation.as_deref().map(Fluctuation::parse).transpose().map_err(|e| e.in_context(&file))?,
            orientation_error_bars: raw.orientation_error_bars,
            orientation_ik: match raw.orientation_estimator.as_deref() {
                None => None,
                Some(name) => Some(
                    crate::settings::parse_orientation_estimator(name)
                        .ok_or_else(|| Error::invalid(&file, "orientation_estimator", name, "expected \"ik\" or \"closing\""))?,
                ),
            },
        };
        let model = raw.model.map(|m| resolve(&m, path));
        Ok((Study { model, limit_cases, scenario, events, analysis_joint }, settings))
    }

    /// Checks the study's joints against `model` (a study file is written for one arm, and
    /// `--model` may give another): every joint exists and moves, no joint fails twice, and
    /// every angle lies inside its joint's physical range. Errors name `context`.
    pub fn check_against(&self, model: &Model, context: &str) -> Result<()> {
        let mut seen = Vec::new();
        for (k, e) in self.events.iter().enumerate() {
            let ctx = format!("{context}: scenario.events[{}]", k + 1);
            let (joint, angle, name) = match *e {
                StudyEvent::Locked { joint, at: LockAt::Angle(a) } => (joint, Some(a), "angle"),
                StudyEvent::Locked { joint, at: LockAt::Worst } => (joint, None, "angle"),
                StudyEvent::FreeSwinging { joint, stop } => (joint, Some(stop), "stop"),
            };
            let i = model.check_moving(joint, &ctx)?;
            if seen.contains(&joint) {
                return Err(Error::invalid(ctx, "joint", joint, "this joint already failed in an earlier event"));
            }
            seen.push(joint);
            let limits = model.joints[i].limits;
            if let Some(a) = angle.filter(|a| !limits.contains(*a)) {
                return Err(Error::invalid(
                    ctx,
                    name,
                    a.to_degrees(),
                    format!("outside the joint's physical range {:?}", limits.degrees()),
                ));
            }
        }
        model.check_moving(self.analysis_joint, &format!("{context}: analysis"))?;
        Ok(())
    }

    /// The limits case whose artificial limits a `LockAt::Worst` event reads: the first with
    /// the scenario's task.
    pub fn scenario_case(&self) -> Option<usize> {
        self.limit_cases.iter().position(|t| *t == self.scenario)
    }

    /// The study with every absolute threshold of a volume (W_P, W_OP, W_OF) multiplied by
    /// `factor`, rounded to four significant digits: the paper's 1500 m³ on another arm, as
    /// the same fraction of that arm's healthy W_P.
    pub fn scaled_volumes(&self, factor: f64) -> Study {
        let scale = |t: &Task| Task::new(scaled(&t.criterion, factor), t.mode);
        Study { limit_cases: self.limit_cases.iter().map(scale).collect(), scenario: scale(&self.scenario), ..self.clone() }
    }

    /// Whether any threshold is an absolute volume.
    pub fn has_absolute_volumes(&self) -> bool {
        self.limit_cases.iter().chain([&self.scenario]).any(|t| absolute_volume(&t.criterion).is_some())
    }
}

/// The threshold of `c` when it is an absolute volume (W_P, W_OP, W_OF, m³).
fn absolute_volume(c: &Criterion) -> Option<f64> {
    use crate::ckpi::SubIndex::*;
    match (c.measure, c.threshold) {
        (Measure::Index(ReachableVolume | PartialOrientationVolume | FullOrientationVolume), Some(Threshold::Constant(x))) => Some(x),
        _ => None,
    }
}

/// `c` with an absolute volume threshold times `factor` (4 significant digits); others as is.
fn scaled(c: &Criterion, factor: f64) -> Criterion {
    match absolute_volume(c) {
        Some(x) => Criterion { threshold: Some(Threshold::Constant(significant(x * factor, 4))), ..*c },
        None => *c,
    }
}

/// `x` rounded to `digits` significant digits.
fn significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let p = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    (x * p).round() / p
}

fn event(ctx: &str, e: &RawEvent) -> Result<StudyEvent> {
    let joint = JointNumber(e.joint);
    let deg = |name: &str, v: f64| -> Result<f64> {
        if v.is_finite() {
            Ok(v.to_radians())
        } else {
            Err(Error::invalid(ctx, name, v, "must be a finite number of degrees"))
        }
    };
    match e.kind.as_str() {
        "locked" => {
            if let Some(s) = e.stop {
                return Err(Error::invalid(ctx, "stop", s, "a locked event takes `angle`, not `stop`"));
            }
            let at = match &e.angle {
                None => return Err(Error::invalid(ctx, "angle", "(missing)", "a locked event needs `angle`: degrees or \"worst\"")),
                Some(toml::Value::String(s)) if s == "worst" => LockAt::Worst,
                Some(toml::Value::Float(a)) => LockAt::Angle(deg("angle", *a)?),
                Some(toml::Value::Integer(a)) => LockAt::Angle(deg("angle", *a as f64)?),
                Some(v) => return Err(Error::invalid(ctx, "angle", v, "expected degrees or \"worst\"")),
            };
            Ok(StudyEvent::Locked { joint, at })
        }
        "free-swinging" => {
            if let Some(a) = &e.angle {
                return Err(Error::invalid(ctx, "angle", a, "a free-swinging event takes `stop`, not `angle`"));
            }
            let stop = e.stop.ok_or_else(|| Error::invalid(ctx, "stop", "(missing)", "a free-swinging event needs `stop` in degrees"))?;
            Ok(StudyEvent::FreeSwinging { joint, stop: deg("stop", stop)? })
        }
        other => Err(Error::invalid(ctx, "kind", format!("\"{other}\""), "expected \"locked\" or \"free-swinging\"")),
    }
}

/// A model named in a study file: a preset name as it is, a path relative to the file.
fn resolve(spec: &str, study: &Path) -> String {
    if crate::model::PRESETS.contains(&spec) {
        return spec.to_string();
    }
    let p = Path::new(spec);
    if p.is_absolute() {
        return spec.to_string();
    }
    study.parent().map_or_else(|| PathBuf::from(spec), |d| d.join(p)).display().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<(Study, StudySettings)> {
        Study::from_toml(text, Path::new("studies/s.toml"))
    }

    #[test]
    fn an_empty_study_is_the_papers() {
        let (s, set) = parse("").unwrap();
        assert_eq!(s, Study::paper());
        assert_eq!(set, StudySettings::default());
        assert_eq!(Study::paper().scenario_case(), Some(4));
    }

    #[test]
    fn a_study_file_sets_cases_scenario_analysis_and_settings() {
        let (s, set) = parse(
            r#"
model = "../models/arm.toml"
samples = 5000
step = 2
fluctuation = "cv"
cost_transform = "flip"
orientation_error_bars = true
orientation_estimator = "closing"
[[limits]]
criterion = "volume-ratio:0.5"
mode = "maintain"
[scenario]
criterion = "ckpi:0.006"
mode = "release"
[[scenario.events]]
kind = "locked"
joint = 3
angle = -20
[[scenario.events]]
kind = "free-swinging"
joint = 5
stop = 10.5
[analysis]
joint = 2
"#,
        )
        .unwrap();
        assert_eq!(s.model.as_deref(), Some("studies/../models/arm.toml"));
        assert_eq!(s.limit_cases.len(), 1);
        assert_eq!(s.limit_cases[0].mode, Mode::Maintain);
        assert_eq!(s.events[0], StudyEvent::Locked { joint: JointNumber(3), at: LockAt::Angle((-20f64).to_radians()) });
        assert_eq!(s.events[1], StudyEvent::FreeSwinging { joint: JointNumber(5), stop: 10.5f64.to_radians() });
        assert_eq!(s.analysis_joint, JointNumber(2));
        assert_eq!((set.samples, set.step), (Some(5000), Some(2f64.to_radians())));
        assert_eq!((set.fluctuation, set.cost_transform), (Some(Fluctuation::Cv), Some(CostTransform::Flip)));
        assert_eq!((set.orientation_error_bars, set.orientation_ik), (Some(true), Some(false)));
        assert_eq!(s.scenario_case(), None);
    }

    #[test]
    fn bad_study_files_name_the_field_and_value() {
        for (text, needle) in [
            ("samples = 10\nfoo = 1", "unknown field `foo`"),
            ("[[limits]]\ncriterion = \"volume:-1\"\nmode = \"release\"", "limits[1]"),
            ("[[limits]]\ncriterion = \"volume:1\"\nmode = \"hold\"", "hold"),
            ("step = nan", "step"),
            ("fluctuation = \"range\"", "fluctuation = range"),
            ("cost_transform = \"log\"", "cost_transform"),
            ("orientation_error_bars = \"yes\"", "orientation_error_bars"),
            ("orientation_estimator = \"coverage\"", "orientation_estimator = coverage"),
            (
                "[scenario]\ncriterion = \"ckpi:0.006\"\nmode = \"release\"\n[[scenario.events]]\nkind = \"locked\"\njoint = 2\nangle = \"best\"",
                "\"best\"",
            ),
            (
                "[scenario]\ncriterion = \"ckpi:0.006\"\nmode = \"release\"\n[[scenario.events]]\nkind = \"free-swinging\"\njoint = 2",
                "needs `stop`",
            ),
            (&"[[limits]]\ncriterion = \"volume:1\"\nmode = \"release\"\n".repeat(6), "at most 5"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("studies/s.toml"), "{text}: {e}");
        }
    }

    #[test]
    fn a_study_is_checked_against_the_arm_it_runs_on() {
        let arm = crate::model::preset("ssrms-5m").unwrap();
        Study::paper().check_against(&arm, "study").unwrap();
        let mut s = Study::paper();
        s.analysis_joint = JointNumber(9);
        assert!(s.check_against(&arm, "study").unwrap_err().to_string().contains("analysis"));
        let mut s = Study::paper();
        s.events[1] = StudyEvent::FreeSwinging { joint: JointNumber(2), stop: 0.0 };
        assert!(s.check_against(&arm, "study").unwrap_err().to_string().contains("already failed"));
        s.events[1] = StudyEvent::FreeSwinging { joint: JointNumber(6), stop: 4.0 };
        assert!(s.check_against(&arm, "study").unwrap_err().to_string().contains("outside"));
    }

    #[test]
    fn only_absolute_volume_thresholds_scale() {
        let s = Study::paper().scaled_volumes(0.001234567);
        let c: Vec<String> = s.limit_cases.iter().map(|t| t.criterion.to_string()).collect();
        assert_eq!(c, ["volume-ratio:0.4", "volume:1.852", "volume-ratio:0.4", "volume:1.852", "ckpi:0.006"]);
        assert!(Study::paper().has_absolute_volumes());
        assert_eq!(Study::paper().scaled_volumes(1.0), Study::paper());
        assert_eq!(significant(4711.4, 2), 4700.0);
    }
}
