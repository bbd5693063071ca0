//! What the experiments write: `trials.csv`, the Fig. 8 and Fig. 9 tables
//! and charts, and `summary.json` with exactly the keys of SPEC.md section 4.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::charts::{method_colour, save_bar_panels, save_line_panels, BarPanel, Panel, Series};
use crate::experiment::{Episode, RunResult};

/// Window of the success moving average behind `trials_to_80pct`.
pub const SUCCESS_WINDOW: usize = 50;

/// Writes one output file; the error names the file and says in the OS's
/// words what went wrong (a bare I/O error would not say which file).
pub fn write_file(path: &Path, contents: impl AsRef<[u8]>) -> anyhow::Result<()> {
    std::fs::write(path, contents)
        .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

/// How often the fit-based reward's verdict on a trial (docked or not)
/// is the geometric truth's (SPEC.md section 3 asks for the figure): a
/// learner could drift towards docks that only the fits see.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Agreement {
    pub trials: usize,
    pub agree: usize,
    /// The fits said docked and the geometry did not.
    pub fits_only: usize,
    /// The geometry said docked and the fits did not.
    pub geometry_only: usize,
}

impl Agreement {
    pub fn of<'a>(trials: impl IntoIterator<Item = &'a Episode>) -> Agreement {
        let mut a = Agreement::default();
        for e in trials {
            a.trials += 1;
            match (e.docked, e.geometric_docked) {
                (true, false) => a.fits_only += 1,
                (false, true) => a.geometry_only += 1,
                _ => a.agree += 1,
            }
        }
        a
    }
}

impl std::fmt::Display for Agreement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "agree in {:.4} ({} of {}); the fits alone said docked in {}, the geometry alone in {}",
            self.agree as f64 / self.trials.max(1) as f64,
            self.agree,
            self.trials,
            self.fits_only,
            self.geometry_only
        )
    }
}

/// Moving average over the last `window` values (shorter at the start).
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(values.len());
    let mut sum = 0.0;
    for (i, v) in values.iter().enumerate() {
        sum += v;
        if i >= window {
            sum -= values[i - window];
        }
        out.push(sum / (i + 1).min(window) as f64);
    }
    out
}

/// Whether a moving average of success reaches `level`. The averages are
/// of fractions k / runs, and one whose exact value is the level (0.8 is
/// 280 / 350 over 7 runs and 50 trials) can come out a rounding below it:
/// the tolerance, far below one success in any window, counts it.
pub(crate) fn reaches(average: f64, level: f64) -> bool {
    average >= level - 1e-9
}

/// The first trial (1-based) after which the moving average of success
/// over [`SUCCESS_WINDOW`] trials stays at or above 0.8; `None` if it never
/// does. Averages over fewer than a full window do not count.
pub fn trials_to_80pct(success: &[f64]) -> Option<usize> {
    if success.len() < SUCCESS_WINDOW {
        return None;
    }
    let ma = moving_average(success, SUCCESS_WINDOW);
    let mut first = None;
    for (i, v) in ma.iter().enumerate().skip(SUCCESS_WINDOW - 1) {
        if reaches(*v, 0.8) {
            first.get_or_insert(i + 1);
        } else {
            first = None;
        }
    }
    first
}

/// Per-trial means over the runs of one method.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curves {
    pub success: Vec<f64>,
    pub ret: Vec<f64>,
    pub steps: Vec<f64>,
}

/// Averages the runs trial by trial.
pub fn mean_curves(runs: &[RunResult]) -> Curves {
    let lists: Vec<&[Episode]> = runs.iter().map(|r| r.trials.as_slice()).collect();
    mean_episode_curves(&lists)
}

/// Averages lists of episodes trial by trial (over the shortest).
pub fn mean_episode_curves(lists: &[&[Episode]]) -> Curves {
    let n = lists.iter().map(|l| l.len()).min().unwrap_or(0);
    let k = lists.len().max(1) as f64;
    let mean = |f: &dyn Fn(&Episode) -> f64| -> Vec<f64> {
        (0..n)
            .map(|t| lists.iter().map(|l| f(&l[t])).sum::<f64>() / k)
            .collect()
    };
    Curves {
        success: mean(&|e| e.docked as u8 as f64),
        ret: mean(&|e| e.ret),
        steps: mean(&|e| e.steps as f64),
    }
}

/// Writes `<stem>.csv` and `<stem>.png`: per arm, the mean success (moving
/// average over [`SUCCESS_WINDOW`] trials) and the mean return (MA 10) per
/// trial. Arms are coloured by [`method_colour`] of their name.
pub fn arms_chart(
    dir: &Path,
    stem: &str,
    success_title: &str,
    arms: &[(&str, Curves)],
) -> anyhow::Result<()> {
    let mut csv = String::from("arm,trial,success,mean_return\n");
    let mut success = Vec::new();
    let mut ret = Vec::new();
    let pts = |v: &[f64], w| -> Vec<(f64, f64)> {
        moving_average(v, w)
            .into_iter()
            .enumerate()
            .map(|(i, y)| ((i + 1) as f64, y))
            .collect()
    };
    for (name, c) in arms {
        for t in 0..c.success.len() {
            let _ = writeln!(csv, "{name},{},{:.4},{:.4}", t + 1, c.success[t], c.ret[t]);
        }
        success.push((name.to_string(), pts(&c.success, SUCCESS_WINDOW)));
        ret.push((name.to_string(), pts(&c.ret, 10)));
    }
    write_file(&dir.join(format!("{stem}.csv")), csv)?;
    let y_ret = span(ys(&ret), 0.0, 1.05);
    let title = format!("{success_title} (success, MA {SUCCESS_WINDOW})");
    save_line_panels(
        &dir.join(format!("{stem}.png")),
        &[
            Panel {
                title: &title,
                x_label: "trial",
                y_label: "docked (mean over runs)",
                y_range: (0.0, 1.0),
                series: series(&success),
            },
            Panel {
                title: "average reinforcement per trial",
                x_label: "trial",
                y_label: "return (mean over runs, MA 10)",
                y_range: y_ret,
                series: series(&ret),
            },
        ],
        (1200, 450),
    )?;
    Ok(())
}

/// The first trial (1-based) at which the moving average of success over
/// [`SUCCESS_WINDOW`] trials reaches `level` (full windows only).
pub fn trials_to_reach(success: &[f64], level: f64) -> Option<usize> {
    let ma = moving_average(success, SUCCESS_WINDOW);
    ma.iter()
        .enumerate()
        .skip(SUCCESS_WINDOW - 1)
        .find(|(_, v)| reaches(**v, level))
        .map(|(i, _)| i + 1)
}

/// One method's line of `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MethodSummary {
    pub success_random: f64,
    #[serde(rename = "success_A")]
    pub success_a: f64,
    #[serde(rename = "success_B")]
    pub success_b: f64,
    #[serde(rename = "success_C")]
    pub success_c: f64,
    pub mean_steps_random: f64,
    pub trials_to_80pct: Option<usize>,
    pub mean_return_first_30: f64,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub runs: usize,
    pub trials: usize,
    pub methods: BTreeMap<String, MethodSummary>,
}

/// Summarises one method's runs: greedy success means over runs, and the
/// learning-speed figures on the runs' mean curve.
pub fn summarise(runs: &[RunResult]) -> MethodSummary {
    let k = runs.len().max(1) as f64;
    let mean = |f: &dyn Fn(&RunResult) -> f64| runs.iter().map(f).sum::<f64>() / k;
    let curves = mean_curves(runs);
    let first = curves.ret.len().min(30);
    MethodSummary {
        success_random: mean(&|r| r.random.success),
        success_a: mean(&|r| r.a.success),
        success_b: mean(&|r| r.b.success),
        success_c: mean(&|r| r.c.success),
        mean_steps_random: mean(&|r| r.random.mean_steps),
        trials_to_80pct: trials_to_80pct(&curves.success),
        mean_return_first_30: curves.ret[..first].iter().sum::<f64>() / first.max(1) as f64,
    }
}

/// `trials.csv` of one run (SPEC.md section 4's columns).
pub fn trials_csv(trials: &[Episode]) -> String {
    let mut s = String::from("trial,steps,return,docked,geometric_docked,explored_t\n");
    for (i, e) in trials.iter().enumerate() {
        let _ = writeln!(
            s,
            "{},{},{:.4},{},{},{:.5}",
            i + 1,
            e.steps,
            e.ret,
            e.docked as u8,
            e.geometric_docked as u8,
            e.temperature
        );
    }
    s
}

/// Writes `learning_curve.png` for one run: success and steps per trial,
/// as moving averages over 20 trials.
pub fn learning_curve_png(path: &Path, method: &str, trials: &[Episode]) -> anyhow::Result<()> {
    let success: Vec<f64> = trials.iter().map(|e| e.docked as u8 as f64).collect();
    let steps: Vec<f64> = trials.iter().map(|e| e.steps as f64).collect();
    let pts = |v: Vec<f64>| -> Vec<(f64, f64)> {
        v.into_iter()
            .enumerate()
            .map(|(i, y)| ((i + 1) as f64, y))
            .collect()
    };
    let colour = method_colour(method);
    let steps = moving_average(&steps, 20);
    let y_steps = span(steps.iter().copied(), 0.0, STEPS_TOP);
    save_line_panels(
        path,
        &[
            Panel {
                title: "success rate (moving average of 20 trials)",
                x_label: "trial",
                y_label: "success rate",
                y_range: (0.0, 1.0),
                series: vec![Series {
                    name: method,
                    colour,
                    points: pts(moving_average(&success, 20)),
                }],
            },
            Panel {
                title: "steps per trial (moving average of 20 trials)",
                x_label: "trial",
                y_label: "steps",
                y_range: y_steps,
                series: vec![Series {
                    name: method,
                    colour,
                    points: pts(steps),
                }],
            },
        ],
        (1200, 450),
    )?;
    Ok(())
}

/// The usual top of a steps axis: the default episode's 20 steps, and one
/// more, so the charts of one task compare by eye.
const STEPS_TOP: f64 = 21.0;

/// A chart's value range: at least `lo..hi`, stretched (with 5 % room) to
/// take every finite value, so that a longer episode or a negative return
/// stays on the chart.
fn span(values: impl IntoIterator<Item = f64>, lo: f64, hi: f64) -> (f64, f64) {
    let (mut a, mut b) = (lo, hi);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        a = a.min(v);
        b = b.max(v);
    }
    let pad = 0.05 * (b - a);
    (
        if a < lo { a - pad } else { a },
        if b > hi { b + pad } else { b },
    )
}

/// Every y value of a set of named series.
fn ys<'a>(v: &'a [(String, Vec<(f64, f64)>)]) -> impl Iterator<Item = f64> + 'a {
    v.iter().flat_map(|s| s.1.iter().map(|p| p.1))
}

fn series(v: &[(String, Vec<(f64, f64)>)]) -> Vec<Series<'_>> {
    v.iter()
        .map(|(m, p)| Series {
            name: m,
            colour: method_colour(m),
            points: p.clone(),
        })
        .collect()
}

/// Writes `fig8.csv` and `fig8.png`: the mean over runs of the reward per
/// trial and of the steps per trial, for each method.
pub fn fig8(dir: &Path, results: &[(String, Vec<RunResult>)]) -> anyhow::Result<()> {
    let mut csv = String::from("method,trial,mean_return,mean_steps,success\n");
    let mut ret_series = Vec::new();
    let mut step_series = Vec::new();
    for (method, runs) in results {
        let c = mean_curves(runs);
        for t in 0..c.ret.len() {
            let _ = writeln!(
                csv,
                "{method},{},{:.4},{:.3},{:.4}",
                t + 1,
                c.ret[t],
                c.steps[t],
                c.success[t]
            );
        }
        let pts = |v: &[f64]| -> Vec<(f64, f64)> {
            moving_average(v, 10)
                .into_iter()
                .enumerate()
                .map(|(i, y)| ((i + 1) as f64, y))
                .collect()
        };
        ret_series.push((method.clone(), pts(&c.ret)));
        step_series.push((method.clone(), pts(&c.steps)));
    }
    write_file(&dir.join("fig8.csv"), csv)?;
    let y_ret = span(ys(&ret_series), 0.0, 1.05);
    let y_steps = span(ys(&step_series), 0.0, STEPS_TOP);
    save_line_panels(
        &dir.join("fig8.png"),
        &[
            Panel {
                title: "average reinforcement per trial",
                x_label: "trial",
                y_label: "return (mean over runs, MA 10)",
                y_range: y_ret,
                series: series(&ret_series),
            },
            Panel {
                title: "steps per trial",
                x_label: "trial",
                y_label: "steps (mean over runs, MA 10)",
                y_range: y_steps,
                series: series(&step_series),
            },
        ],
        (1200, 450),
    )?;
    Ok(())
}

/// Writes `fig9.csv` and `fig9.png`: greedy success and mean trial length
/// after learning, from random starts and from A, B and C.
pub fn fig9(dir: &Path, results: &[(String, Vec<RunResult>)]) -> anyhow::Result<()> {
    let starts = ["random", "A", "B", "C"];
    let mut csv = String::from("method,start,success,mean_steps\n");
    let mut success_bars = Vec::new();
    let mut steps_bars = Vec::new();
    for (method, runs) in results {
        let k = runs.len().max(1) as f64;
        let pick = |r: &RunResult, i: usize| match i {
            0 => r.random.clone(),
            1 => r.a.clone(),
            2 => r.b.clone(),
            _ => r.c.clone(),
        };
        let mut sv = Vec::new();
        let mut tv = Vec::new();
        for (i, start) in starts.iter().enumerate() {
            let s = runs.iter().map(|r| pick(r, i).success).sum::<f64>() / k;
            let t = runs.iter().map(|r| pick(r, i).mean_steps).sum::<f64>() / k;
            let _ = writeln!(csv, "{method},{start},{s:.4},{t:.3}");
            sv.push(s);
            tv.push(t);
        }
        success_bars.push((method.as_str(), sv));
        steps_bars.push((method.as_str(), tv));
    }
    write_file(&dir.join("fig9.csv"), csv)?;
    let steps_top = span(steps_bars.iter().flat_map(|b| b.1.clone()), 0.0, STEPS_TOP).1;
    save_bar_panels(
        &dir.join("fig9.png"),
        &[
            BarPanel {
                title: "greedy success after learning",
                y_label: "success rate",
                y_max: 1.0,
                groups: starts.to_vec(),
                bars: success_bars,
            },
            BarPanel {
                title: "mean trial length after learning",
                y_label: "steps",
                y_max: steps_top,
                groups: starts.to_vec(),
                bars: steps_bars,
            },
        ],
        (1200, 450),
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Charts keep their usual range, and stretch past it only for values
    /// that would fall off: long episodes, negative returns.
    #[test]
    fn chart_ranges_take_every_value() {
        assert_eq!(span([3.0, 12.0], 0.0, STEPS_TOP), (0.0, STEPS_TOP));
        let (lo, hi) = span([3.0, 80.0, f64::NAN], 0.0, STEPS_TOP);
        assert_eq!(lo, 0.0);
        assert!(hi > 80.0, "{hi}");
        let (lo, hi) = span([-2.0, 0.5], 0.0, 1.05);
        assert!(lo < -2.0, "{lo}");
        assert_eq!(hi, 1.05);
    }

    #[test]
    fn trials_to_80pct_needs_the_average_to_stay_up() {
        let mut s = vec![0.0; 60];
        s.extend(vec![1.0; 100]);
        // 40 of the last 50 are ones at trial 100.
        assert_eq!(trials_to_80pct(&s), Some(100));
        s.extend(vec![0.0; 30]);
        assert_eq!(trials_to_80pct(&s), None);
        assert_eq!(trials_to_80pct(&[1.0; 10]), None);
    }

    #[test]
    fn a_failed_write_names_the_file_and_the_os_error() {
        let path = std::env::temp_dir()
            .join(format!("topoq-sim-no-such-folder-{}", std::process::id()))
            .join("fig8.csv");
        let err = write_file(&path, "x").unwrap_err().to_string();
        assert!(
            err.starts_with(&format!("cannot write {}: ", path.display())),
            "{err}"
        );
        assert!(err.contains("No such file or directory"), "{err}");
    }

    /// Seven runs' mean successes over 50 trials whose mean is exactly 0.8
    /// (280 of 350), summed in this order, come out at 0.7999999999999997.
    #[test]
    fn an_average_of_exactly_the_level_reaches_it() {
        let k = [
            6, 6, 5, 5, 6, 5, 6, 5, 4, 6, 6, 7, 7, 5, 4, 6, 6, 4, 7, 5, 6, 7, 7, 7, 6, 4, 7, 6, 6,
            4, 5, 6, 6, 7, 5, 6, 7, 6, 4, 5, 4, 6, 4, 5, 4, 6, 7, 6, 4, 6,
        ];
        assert_eq!((k.len(), k.iter().sum::<i32>()), (SUCCESS_WINDOW, 280));
        let success: Vec<f64> = k.iter().map(|k| *k as f64 / 7.0).collect();
        assert!(moving_average(&success, SUCCESS_WINDOW)[49] < 0.8);
        assert_eq!(trials_to_80pct(&success), Some(50));
        assert_eq!(trials_to_reach(&success, 0.8), Some(50));
    }

    #[test]
    fn agreement_counts_each_kind_of_verdict() {
        let e = |docked, geometric_docked| Episode {
            steps: 1,
            ret: 0.0,
            docked,
            geometric_docked,
            temperature: 0.0,
            waited: 0,
        };
        let trials = [
            e(true, true),
            e(false, false),
            e(true, false),
            e(false, true),
            e(true, false),
        ];
        let a = Agreement::of(&trials);
        assert_eq!(
            (a.trials, a.agree, a.fits_only, a.geometry_only),
            (5, 2, 2, 1)
        );
        assert!(a.to_string().starts_with("agree in 0.4000 (2 of 5)"), "{a}");
    }

    #[test]
    fn moving_average_is_exact() {
        assert_eq!(
            moving_average(&[1.0, 3.0, 5.0, 7.0], 2),
            vec![1.0, 2.0, 4.0, 6.0]
        );
    }
}
