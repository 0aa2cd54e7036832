//! The bench's plots, each as SVG and PNG (plotters; text in the bundled DejaVu Sans, so no
//! system fonts are needed). Drawn from the summary and the rows alone. Pure: no Bevy.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::report::PUBLISHED_CYCLE_TIMES;
use super::summary::{Row, Summary};
use crate::graph::HpircStage;
use crate::metrics::{Fate, Whereabouts};
use std::collections::BTreeSet;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const SIZE: (u32, u32) = (900, 520);

/// One plot, in both formats.
pub struct Plot {
    /// File stem: `harvest_rate` gives `harvest_rate.svg` and `harvest_rate.png`.
    pub name: &'static str,
    pub title: &'static str,
    pub svg: String,
    pub png: Vec<u8>,
}

#[derive(Clone, Copy)]
enum Chart {
    /// Picked / in reach per scene and strategy, with the Wilson interval.
    HarvestRate,
    /// The distribution of HPIRC's CPU time per attempt, as cumulative shares.
    PlanningTime,
    /// Simulated seconds per picked apple, beside published robots' figures.
    CycleTime,
    /// G's path per picked apple over the oracle's on the same tree.
    PathCost,
    /// The apples in reach per scene and strategy, by where they went.
    Whereabouts,
}

impl Chart {
    fn name(self) -> &'static str {
        match self {
            Chart::HarvestRate => "harvest_rate",
            Chart::PlanningTime => "planning_time",
            Chart::CycleTime => "cycle_time",
            Chart::PathCost => "path_cost",
            Chart::Whereabouts => "whereabouts",
        }
    }

    fn title(self) -> &'static str {
        match self {
            Chart::HarvestRate => "Harvest rate (picked / in reach), 95 % Wilson interval",
            Chart::PlanningTime => "Planning time per attempt (CPU), cumulative share",
            Chart::CycleTime => "Cycle time per picked apple (median, bar to p95)",
            Chart::PathCost => "G's path per picked apple against the oracle's, same tree (median, bar to p95)",
            Chart::Whereabouts => "Where the apples in reach went (share of them)",
        }
    }
}

/// Registers the bundled font with plotters, once.
fn register_font() {
    static FONT_ONCE: std::sync::Once = std::sync::Once::new();
    FONT_ONCE.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).unwrap_or_else(|_| panic!("the bundled font parses"));
    });
}

/// Something plotters can draw on any backend.
trait Drawing {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// A drawing rendered twice, as SVG and as PNG.
fn both_formats(name: &'static str, title: &'static str, drawing: &impl Drawing) -> Result<Plot, String> {
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        drawing.draw(&area)?;
        area.present().map_err(|e| e.to_string())?;
    }
    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let area = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        drawing.draw(&area)?;
        area.present().map_err(|e| e.to_string())?;
    }
    Ok(Plot { name, title, svg, png: encode_png(&rgb)? })
}

/// One of the bench's charts of its results.
struct BenchChart<'a> {
    chart: Chart,
    summaries: &'a [Summary],
    rows: &'a [Row],
}

impl Drawing for BenchChart<'_> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        draw(self.chart, area, self.summaries, self.rows)
    }
}

/// The plots of a bench's results. Charts with nothing to draw (no HPIRC attempts, no picks) are
/// left out.
pub fn plots(summaries: &[Summary], rows: &[Row]) -> Result<Vec<Plot>, String> {
    register_font();
    let mut out = Vec::new();
    for chart in [Chart::HarvestRate, Chart::Whereabouts, Chart::PlanningTime, Chart::CycleTime, Chart::PathCost] {
        let empty = match chart {
            Chart::HarvestRate => summaries.iter().all(|s| s.harvest_rate.rate.is_none()),
            Chart::PlanningTime => summaries.iter().all(|s| s.planning_time_ms.n == 0),
            Chart::CycleTime => summaries.iter().all(|s| s.cycle_time_s.median.is_none()),
            Chart::PathCost => summaries.iter().all(|s| s.path_vs_oracle.as_ref().is_none_or(|p| p.median.is_none())),
            Chart::Whereabouts => summaries.iter().all(|s| s.in_reach_whereabouts.is_empty()),
        };
        if empty {
            continue;
        }
        out.push(both_formats(chart.name(), chart.title(), &BenchChart { chart, summaries, rows })?);
    }
    Ok(out)
}

/// The title of [`crop_depth_plot`].
pub const CROP_DEPTH_TITLE: &str = "Apples in reach by depth behind the canopy face, cumulative share";

/// `pomona crop --plot`'s chart: for each scene (its label, and its apples' depths behind the
/// canopy face in metres), the share of its apples in reach hanging at most so deep, with the
/// 15 cm that the crop table counts past.
pub fn crop_depth_plot(series: &[(String, Vec<f64>)]) -> Result<Plot, String> {
    register_font();
    both_formats("crop_depth", CROP_DEPTH_TITLE, &DepthChart { series })
}

struct DepthChart<'a> {
    series: &'a [(String, Vec<f64>)],
}

impl Drawing for DepthChart<'_> {
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        area.fill(&WHITE).map_err(e)?;
        let cm: Vec<(&String, Vec<f64>)> = self.series.iter().map(|(name, d)| {
            let mut v: Vec<f64> = d.iter().map(|m| m * 100.0).collect();
            v.sort_by(f64::total_cmp);
            (name, v)
        }).collect();
        let lo = cm.iter().filter_map(|(_, v)| v.first().copied()).fold(0.0, f64::min).floor();
        let hi = cm.iter().filter_map(|(_, v)| v.last().copied()).fold(20.0, f64::max).ceil();
        let mut ctx = ChartBuilder::on(area).caption(CROP_DEPTH_TITLE, ("sans-serif", 20)).margin(12).x_label_area_size(45).y_label_area_size(60).build_cartesian_2d(lo..hi, 0.0..1.0).map_err(e)?;
        ctx.configure_mesh().x_desc("depth behind the face (cm; negative: in front of it)").y_desc("share of apples in reach").label_style(("sans-serif", 14)).draw().map_err(e)?;
        ctx.draw_series(LineSeries::new([(15.0, 0.0), (15.0, 1.0)], BLACK.mix(0.6).stroke_width(2))).map_err(e)?.label("15 cm").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.6).stroke_width(2)));
        let palette = [RGBColor(90, 160, 60), RGBColor(40, 100, 190), RGBColor(230, 120, 20), RGBColor(170, 40, 110), RGBColor(120, 120, 120)];
        for (i, (name, v)) in cm.iter().enumerate() {
            let n = v.len() as f64;
            let steps: Vec<(f64, f64)> = v.iter().enumerate().flat_map(|(k, d)| [(*d, k as f64 / n), (*d, (k + 1) as f64 / n)]).collect();
            let c = palette[i % palette.len()];
            ctx.draw_series(LineSeries::new(steps, c.stroke_width(2))).map_err(e)?.label(format!("{name} (n = {})", v.len())).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        ctx.configure_series_labels().position(SeriesLabelPosition::LowerRight).background_style(WHITE.mix(0.85)).border_style(BLACK).label_font(("sans-serif", 14)).draw().map_err(e)?;
        Ok(())
    }
}

fn encode_png(rgb: &[u8]) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    crate::sensing::output::encode_png(&mut bytes, SIZE.0, SIZE.1, png::ColorType::Rgb, png::BitDepth::Eight, rgb).map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// A strategy's colour, the same in every plot (by [`Summary::label`]): with leaves as walls,
/// paler.
fn colour(label: &str) -> RGBColor {
    let (strategy, walls) = match label.split_once(", ") {
        Some((strategy, _)) => (strategy, true),
        None => (label, false),
    };
    let RGBColor(r, g, b) = match strategy {
        "hpirc" => RGBColor(230, 120, 20),
        "hpirc-g-frames" => RGBColor(170, 40, 110),
        "grasp-only" => RGBColor(40, 100, 190),
        "oracle" => RGBColor(90, 160, 60),
        "map" => RGBColor(0, 150, 160),
        _ => RGBColor(120, 120, 120),
    };
    let pale = |c: u8| if walls { ((c as u16 + 2 * 255) / 3) as u8 } else { c };
    RGBColor(pale(r), pale(g), pale(b))
}

/// "orchard": the scene's file stem.
fn scene_name(s: &Summary) -> String {
    std::path::Path::new(&s.scene).file_stem().and_then(|n| n.to_str()).unwrap_or(&s.scene).to_owned()
}

/// "orchard / hpirc": the scene's file stem and the strategy's label.
fn group_name(s: &Summary) -> String {
    format!("{} / {}", scene_name(s), s.label())
}

fn draw<DB: DrawingBackend>(chart: Chart, area: &DrawingArea<DB, Shift>, summaries: &[Summary], rows: &[Row]) -> Result<(), String> {
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    area.fill(&WHITE).map_err(e)?;
    match chart {
        Chart::HarvestRate => {
            let bars: Vec<(String, String, f64, [f64; 2])> = summaries
                .iter()
                .filter_map(|s| Some((scene_name(s), s.label(), s.harvest_rate.rate?, s.harvest_rate.ci95?)))
                .collect();
            // Headroom above 1 keeps the legend (up to four strategies) clear of the bars.
            bar_chart(area, chart.title(), "picked / in reach", 1.55, &bars, &[]).map_err(e)
        }
        Chart::CycleTime => {
            let bars: Vec<(String, String, f64, [f64; 2])> = summaries
                .iter()
                .filter_map(|s| Some((scene_name(s), s.label(), s.cycle_time_s.median?, [s.cycle_time_s.median?, s.cycle_time_s.p95?])))
                .collect();
            let top = bars.iter().map(|b| b.3[1]).chain(PUBLISHED_CYCLE_TIMES.iter().map(|p| p.seconds)).fold(1.0, f64::max) * 1.4;
            let marks: Vec<(String, f64)> = PUBLISHED_CYCLE_TIMES.iter().map(|p| (format!("{}: {} s (field)", p.robot, p.seconds), p.seconds)).collect();
            bar_chart(area, chart.title(), "simulated s per apple", top, &bars, &marks).map_err(e)
        }
        Chart::PathCost => {
            let bars: Vec<(String, String, f64, [f64; 2])> = summaries
                .iter()
                .filter(|s| s.strategy != "oracle")
                .filter_map(|s| {
                    let p = s.path_vs_oracle.as_ref()?;
                    Some((scene_name(s), s.label(), p.median?, [p.median?, p.p95?]))
                })
                .collect();
            let top = bars.iter().map(|b| b.3[1]).fold(1.0, f64::max) * 1.3;
            bar_chart(area, chart.title(), "path per apple / oracle's", top, &bars, &[("the oracle".to_owned(), 1.0)]).map_err(e)
        }
        Chart::Whereabouts => whereabouts_chart(area, chart.title(), summaries).map_err(e),
        Chart::PlanningTime => {
            let mut curves = Vec::new();
            for s in summaries.iter().filter(|s| s.planning_time_ms.n > 0) {
                let mut times: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.scene == s.scene && r.strategy == s.strategy && r.leaves == s.leaves)
                    .flat_map(|r| r.planning_time_ms.split(';').filter_map(|t| t.parse::<f64>().ok()))
                    .map(|t| t.max(0.01))
                    .collect();
                times.sort_by(f64::total_cmp);
                curves.push((group_name(s), s.label(), times));
            }
            let max = curves.iter().filter_map(|c| c.2.last().copied()).fold(1.0, f64::max) * 1.5;
            let min = curves.iter().filter_map(|c| c.2.first().copied()).fold(max, f64::min).max(0.01) / 1.5;
            let mut ctx = ChartBuilder::on(area)
                .caption(chart.title(), ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(60)
                .build_cartesian_2d((min..max).log_scale(), 0.0..1.0)
                .map_err(e)?;
            ctx.configure_mesh().x_desc("CPU ms per attempt (log scale)").y_desc("share of attempts").label_style(("sans-serif", 14)).draw().map_err(e)?;
            for (i, (name, strategy, times)) in curves.iter().enumerate() {
                let n = times.len() as f64;
                let steps: Vec<(f64, f64)> = times.iter().enumerate().flat_map(|(k, t)| [(*t, k as f64 / n), (*t, (k + 1) as f64 / n)]).collect();
                // Scenes of one strategy share its colour; their lines differ in darkness.
                let c = colour(strategy).mix(1.0 - 0.25 * (i % 3) as f64);
                ctx.draw_series(LineSeries::new(steps, c.stroke_width(2)))
                    .map_err(e)?
                    .label(format!("{name} (n = {})", times.len()))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            }
            ctx.configure_series_labels().position(SeriesLabelPosition::LowerRight).background_style(WHITE.mix(0.85)).border_style(BLACK).label_font(("sans-serif", 14)).draw().map_err(e)?;
            Ok(())
        }
    }
}

/// The name of the group a segmented axis' label stands at the middle of, if it does.
fn segment_label(names: &[String], v: &SegmentValue<u32>) -> String {
    match v {
        SegmentValue::CenterOf(i) => names.get(*i as usize).cloned().unwrap_or_default(),
        _ => String::new(),
    }
}

/// A fate's colour, the same in every report: picked green, G's own failures blues, HPIRC's
/// stages oranges darkening as the search got further, the rest greys and purples.
fn whereabouts_colour(w: Whereabouts) -> RGBColor {
    match (w.fate, w.hpirc_stage) {
        (Fate::Picked, _) => RGBColor(60, 160, 70),
        (Fate::Gone, _) => RGBColor(150, 190, 230),
        (Fate::Unreachable, _) => RGBColor(90, 140, 200),
        (Fate::NoCertifiedApproach, _) => RGBColor(30, 70, 150),
        (Fate::GraspMissed, _) => RGBColor(20, 160, 170),
        (Fate::HpircFailed, None | Some(HpircStage::NoPose)) => RGBColor(250, 210, 120),
        (Fate::HpircFailed, Some(HpircStage::NotSeen)) => RGBColor(245, 180, 80),
        (Fate::HpircFailed, Some(HpircStage::FewNodes)) => RGBColor(235, 150, 50),
        (Fate::HpircFailed, Some(HpircStage::NoGoal)) => RGBColor(220, 110, 30),
        (Fate::HpircFailed, Some(HpircStage::NotConnected)) => RGBColor(190, 70, 20),
        (Fate::HpircFailed, Some(HpircStage::NotFollowed)) => RGBColor(140, 40, 20),
        (Fate::KnockedOff, _) => RGBColor(170, 60, 150),
        (Fate::DroppedOutsideBin, _) => RGBColor(200, 120, 190),
        (Fate::MovedByHand, _) => RGBColor(120, 120, 120),
        (Fate::OutOfTime, _) => RGBColor(230, 60, 60),
        (Fate::NotAttempted, _) => RGBColor(190, 190, 190),
    }
}

/// One stacked bar per scene and strategy, its parts the shares of its apples in reach by where
/// they went, with a legend of every part that occurs beside it.
fn whereabouts_chart<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, title: &str, summaries: &[Summary]) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    // The first group at the top: a segmented axis counts upwards.
    let groups: Vec<&Summary> = summaries.iter().rev().filter(|s| !s.in_reach_whereabouts.is_empty()).collect();
    let keys: BTreeSet<Whereabouts> = groups.iter().flat_map(|s| s.in_reach_whereabouts.keys().copied()).collect();
    let (chart_area, legend_area) = area.split_horizontally(SIZE.0 - 215);
    let n = groups.len().max(1) as u32;
    let mut ctx = ChartBuilder::on(&chart_area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(250)
        .build_cartesian_2d(0.0..1.0, (0..n - 1).into_segmented())?;
    let names: Vec<String> = groups.iter().map(|s| format!("{} (n = {})", group_name(s), s.in_reach_whereabouts.values().sum::<u64>())).collect();
    ctx.configure_mesh()
        .disable_y_mesh()
        .max_light_lines(1)
        .x_desc("share of the apples in reach")
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .y_labels(n as usize)
        .y_label_formatter(&|v| segment_label(&names, v))
        .draw()?;
    for (i, s) in groups.iter().enumerate() {
        let i = i as u32;
        let end = if i + 1 < n { SegmentValue::Exact(i + 1) } else { SegmentValue::Last };
        let total = s.in_reach_whereabouts.values().sum::<u64>().max(1) as f64;
        let mut from = 0.0;
        for (key, count) in &s.in_reach_whereabouts {
            let to = from + *count as f64 / total;
            let mut part = Rectangle::new([(from, SegmentValue::Exact(i)), (to, end.clone())], whereabouts_colour(*key).filled());
            part.set_margin(6, 6, 0, 0);
            ctx.draw_series(std::iter::once(part))?;
            from = to;
        }
    }
    for (k, key) in keys.iter().enumerate() {
        let y = 50 + 24 * k as i32;
        legend_area.draw(&Rectangle::new([(6, y), (24, y + 14)], whereabouts_colour(*key).filled()))?;
        legend_area.draw(&Text::new(key.to_string(), (30, y), ("sans-serif", 12)))?;
    }
    Ok(())
}

/// Bars with whiskers (`[low, high]`), one per group, labelled by scene and coloured by strategy
/// (a legend says which), and reference lines.
fn bar_chart<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    top: f64,
    bars: &[(String, String, f64, [f64; 2])],
    marks: &[(String, f64)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let n = bars.len().max(1) as u32;
    let mut ctx = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((0..n - 1).into_segmented(), 0.0..top)?;
    let names: Vec<String> = bars.iter().map(|b| b.0.clone()).collect();
    // Scene names fit under their bars: the font shrinks (to 8 px at least) as names grow or
    // bars narrow, at about 0.55 em a character.
    let bar_width = ctx.plotting_area().dim_in_pixel().0 as f64 / n as f64;
    let longest = names.iter().map(|s| s.chars().count()).max().unwrap_or(1).max(1) as f64;
    let x_font = (0.95 * bar_width / (0.55 * longest)).clamp(8.0, 14.0);
    ctx.configure_mesh()
        .disable_x_mesh()
        .max_light_lines(1)
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .x_label_style(("sans-serif", x_font))
        .axis_desc_style(("sans-serif", 14))
        .x_labels(n as usize)
        .x_label_formatter(&|v| segment_label(&names, v))
        .draw()?;
    for (i, (_, strategy, value, [low, high])) in bars.iter().enumerate() {
        let i = i as u32;
        // The discrete range 0..=n-1 has n segments; the last one ends at `Last`.
        let end = if i + 1 < n { SegmentValue::Exact(i + 1) } else { SegmentValue::Last };
        let mut bar = Rectangle::new([(SegmentValue::Exact(i), 0.0), (end, *value)], colour(strategy).filled());
        bar.set_margin(0, 0, 18, 18);
        ctx.draw_series(std::iter::once(bar))?;
        let whisker = vec![(SegmentValue::CenterOf(i), *low), (SegmentValue::CenterOf(i), *high)];
        ctx.draw_series(std::iter::once(PathElement::new(whisker, BLACK.stroke_width(2))))?;
        ctx.draw_series(std::iter::once(Text::new(format!("{value:.2}"), (SegmentValue::Exact(i), *value + top * 0.035), ("sans-serif", 15))))?;
    }
    const MARK_COLOURS: [RGBColor; 3] = [RGBColor(20, 130, 60), RGBColor(130, 40, 160), RGBColor(120, 80, 30)];
    for (k, (label, y)) in marks.iter().enumerate() {
        let c = MARK_COLOURS[k % MARK_COLOURS.len()];
        ctx.draw_series(std::iter::once(PathElement::new(vec![(SegmentValue::Exact(0), *y), (SegmentValue::Last, *y)], c.stroke_width(2))))?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    let mut strategies: Vec<&str> = Vec::new();
    for b in bars {
        if !strategies.contains(&b.1.as_str()) {
            strategies.push(&b.1);
        }
    }
    for strategy in &strategies {
        let c = colour(strategy);
        ctx.draw_series(std::iter::empty::<Rectangle<(SegmentValue<u32>, f64)>>())?
            .label(*strategy)
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], c.filled()));
    }
    if !marks.is_empty() || !strategies.is_empty() {
        ctx.configure_series_labels().position(SeriesLabelPosition::UpperRight).background_style(WHITE.mix(0.9)).border_style(BLACK).label_font(("sans-serif", 14)).draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::summary::{Rate, Spread};
    use super::*;

    #[test]
    fn every_strategy_has_a_colour_of_its_own() {
        let colours: Vec<(u8, u8, u8)> = crate::sim::Strategy::ALL
            .iter()
            .map(|s| {
                let RGBColor(r, g, b) = colour(s.name());
                (r, g, b)
            })
            .collect();
        let distinct: std::collections::BTreeSet<_> = colours.iter().collect();
        assert_eq!(distinct.len(), colours.len(), "{colours:?}");
    }

    fn summary(strategy: &str, picked: u64, times: usize) -> Summary {
        Summary {
            strategy: strategy.into(),
            leaves: "soft".into(),
            scene: "scenes/lab.ron".into(),
            tree_kind: "explicit".into(),
            episodes: 4,
            harvest_rate: Rate::new(picked, 16),
            accessible_harvest_rate: Rate::new(picked, 16),
            accessible_share: Rate::new(16, 16),
            leaf_pushes_per_attempt: None,
            leaf_pushes_at_limit_per_episode: 0.0,
            largest_leaf_swing_deg: 0.0,
            coverage: Rate::new(16, 16),
            in_reach_whereabouts: [("picked", picked), ("hpirc_failed.no_goal", 16 - picked)].iter().filter(|(_, n)| *n > 0).map(|&(k, n)| (k.parse().unwrap(), n)).collect(),
            search_frames_per_episode: 0.0,
            hpirc_success_rate: None,
            planning_time_ms: Spread { n: times, median: Some(3.0), p95: Some(9.0) },
            contacts_per_episode: 0.0,
            wood_contacts_per_episode: 0.0,
            search_wood_contacts_per_episode: 0.0,
            pick_attempts_with_wood: Rate::new(0, 0),
            path_length_m: Spread::of(vec![]),
            path_vs_oracle: (strategy != "oracle").then_some(Spread { n: 4, median: Some(1.5), p95: Some(2.5) }),
            cycle_time_s: Spread { n: 4, median: Some(40.0), p95: Some(55.0) },
            wall_time_s_per_episode: 1.0,
            graph_bytes: Spread::of(vec![]),
            map_bytes: None,
            wood_by_link: Default::default(),
        }
    }

    #[test]
    fn plots_come_in_both_formats_with_their_text() {
        let summaries = [summary("grasp-only", 8, 0), summary("hpirc", 14, 0), summary("oracle", 16, 0)];
        let plots = plots(&summaries, &[]).unwrap();
        let names: Vec<&str> = plots.iter().map(|p| p.name).collect();
        // No planning times in the rows: that chart is left out.
        assert_eq!(names, ["harvest_rate", "whereabouts", "cycle_time", "path_cost"]);
        assert!(plots[3].svg.contains("the oracle") && !plots[3].svg.contains("\noracle\n"), "the oracle is the reference line, not a bar");
        for p in plots.iter().filter(|p| p.name != "whereabouts") {
            assert!(p.svg.starts_with("<svg") && p.svg.contains("\nlab\n") && p.svg.contains("\nhpirc\n"), "{}", p.name);
            assert_eq!(&p.png[1..4], b"PNG");
        }
        assert!(plots[2].svg.contains(PUBLISHED_CYCLE_TIMES[0].robot));
        // Where the apples went: a part per fate, in its colour, named in the legend.
        assert!(plots[1].svg.contains("hpirc_failed.no_goal") && plots[1].svg.contains("lab / oracle (n = 16)"), "{}", plots[1].svg);
        // The bars are drawn in the strategies' colours.
        let pixels = |png_bytes: &[u8]| {
            let mut reader = png::Decoder::new(std::io::Cursor::new(png_bytes)).read_info().unwrap();
            let mut buf = vec![0; reader.output_buffer_size().unwrap()];
            reader.next_frame(&mut buf).unwrap();
            buf
        };
        let has = |buf: &[u8], c: RGBColor| buf.chunks(3).any(|p| p == [c.0, c.1, c.2]);
        let bars = pixels(&plots[0].png);
        assert!(has(&bars, colour("hpirc")) && has(&bars, colour("grasp-only")));
        let parts = pixels(&plots[1].png);
        for key in ["picked", "hpirc_failed.no_goal"] {
            assert!(has(&parts, whereabouts_colour(key.parse().unwrap())), "{key}");
        }
    }
}
