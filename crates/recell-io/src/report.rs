//! One self-contained HTML report per run: no network, no external assets.
//! The page holds the run's data as JSON and draws, with its own small
//! script, the Gantt chart planned vs executed, a top-view replay of the cell
//! with a time slider, time plots with their limits (clearance, separation
//! against the SSM protective distance), marker detections and the run's
//! settings.
//!
//! Opened with `#selftest` the page moves its slider by itself and records
//! on `<body data-selftest=…>` whether the scene followed, and any script
//! error in `<pre id="errors">`: a headless browser can check it
//! (`tests/report_chromium.rs`).
//!
//! Every string of the report (task ids, agents, labels, zone names, status
//! and event texts, marker columns) can come from an input file, so none is
//! ever parsed as markup: the title is HTML-escaped, the JSON block has
//! `<`, `>` and `&` as `\u003c`, `\u003e`, `\u0026` (no `</script>` or
//! `<!--` can end or change the script element), and the page's script puts
//! strings into the document with `textContent` and `setAttribute` only.
//! Numbers that are not finite or beyond ±10¹² are left out before the JSON
//! is written (JSON has no NaN, and the drawing needs finite ranges), and the
//! summary says how many.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// One bar of the Gantt chart.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GanttBar {
    /// Agent (row), e.g. `robot` or `human`.
    pub agent: String,
    /// Task id shown on the bar.
    pub task: String,
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// `planned` or `executed`.
    pub schedule: String,
    /// Category for the colour: `shared`, `unshared`, `travel`, `stop`, …
    pub category: String,
}

/// A polyline in the top view (table outline, zones, field isolines).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Polyline {
    /// Legend or label.
    pub label: String,
    /// Vertices (x, y) in metres, world frame.
    pub points: Vec<[f64; 2]>,
    /// CSS colour.
    pub color: String,
    /// Closed outline.
    pub closed: bool,
}

/// The cell at one instant, for the replay.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Time, s.
    pub t: f64,
    /// Base pose (x, y, yaw) in the world, m and rad.
    pub base: [f64; 3],
    /// Arm reach drawn around the base, m.
    pub arm_reach_m: f64,
    /// TCP position (x, y), m.
    pub tcp: [f64; 2],
    /// Operator joints or capsule centres (x, y), m.
    pub operator: Vec<[f64; 2]>,
    /// Operator capsules seen from above, `[ax, ay, bx, by, radius]`, m
    /// (drawn instead of `operator`'s dots when given).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub operator_capsules: Vec<[f64; 5]>,
    /// Whether the robot was stopped by the supervisor.
    pub stopped: bool,
    /// Short status text.
    pub status: String,
}

/// A time series with an optional limit series drawn with it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimePlot {
    /// Title.
    pub title: String,
    /// Unit of the values.
    pub unit: String,
    /// Named series of (t, value).
    pub series: Vec<(String, Vec<[f64; 2]>)>,
}

/// Everything a report shows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct RunReport {
    /// Page title.
    pub title: String,
    /// Key figures as (label, value).
    pub summary: Vec<(String, String)>,
    /// Gantt bars, planned and executed.
    pub gantt: Vec<GanttBar>,
    /// Static top-view geometry.
    pub scene: Vec<Polyline>,
    /// Replay frames in time order.
    pub frames: Vec<Frame>,
    /// Time plots.
    pub plots: Vec<TimePlot>,
    /// Marker detections, one row each (free-form columns).
    pub markers: Vec<Value>,
    /// The run's settings.
    pub settings: Value,
}

/// The page: style, layout and the drawing script. The data goes into the
/// `application/json` block.
const TEMPLATE: &str = r##"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{font-family:system-ui,sans-serif;margin:1.5em;color:#222;max-width:1200px}
h1{font-size:1.4em}h2{font-size:1.1em;margin-top:1.6em}
table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px;font-size:.9em}
svg{background:#fafafa;border:1px solid #ddd}
#errors{color:#b00}
.legend span{display:inline-block;margin-right:1em}
</style></head><body data-selftest="none">
<h1>__TITLE__</h1>
<table id="summary"></table>
<h2>Schedule: planned vs executed</h2><svg id="gantt" width="1150" height="200"></svg>
<h2>Top view</h2>
<div><input id="slider" type="range" min="0" max="0" value="0" style="width:800px">
<span id="time"></span> <span id="status"></span></div>
<svg id="top" width="800" height="560"></svg>
<h2>Plots</h2><div id="plots"></div>
<h2>Marker detections</h2><table id="markers"></table>
<h2>Settings</h2><pre id="settings"></pre>
<pre id="errors"></pre>
<script>
// In its own element so that it also catches syntax errors of the next one.
var errors=[];
window.onerror=function(m,s,l){errors.push(m+" (line "+l+")");document.getElementById("errors").textContent=errors.join("\n");};
</script>
<script type="application/json" id="data">__DATA__</script>
<script>
"use strict";
const D=JSON.parse(document.getElementById("data").textContent);
const NS="http://www.w3.org/2000/svg";
function el(tag,attrs,parent){const e=document.createElementNS(NS,tag);for(const k in attrs)e.setAttribute(k,attrs[k]);if(parent)parent.appendChild(e);return e;}
function txt(s,x,y,parent,size){const t=el("text",{x:x,y:y,"font-size":size||11},parent);t.textContent=s;return t;}
const COLORS={shared:"#d55e00",unshared:"#0072b2",travel:"#999999",stop:"#cc0000",tool:"#e69f00"};
// Loops, not a spread into Math.max: a long array overflows the call stack.
function lo(a,d){let m=Infinity;for(const v of a)if(v<m)m=v;return m===Infinity?d:m;}
function hi(a,d){let m=-Infinity;for(const v of a)if(v>m)m=v;return m===-Infinity?d:m;}
function colour(c){return Object.prototype.hasOwnProperty.call(COLORS,c)?COLORS[c]:"#56b4e9";}
function drawSummary(){const t=document.getElementById("summary");for(const [k,v] of D.summary){const r=t.insertRow();r.insertCell().textContent=k;r.insertCell().textContent=v;}}
function drawGantt(){
 const svg=document.getElementById("gantt");const bars=D.gantt;if(!bars.length){txt("no schedule",10,20,svg);return;}
 const rows=[];for(const b of bars){const key=b.agent+" ("+b.schedule+")";if(!rows.includes(key))rows.push(key);}
 rows.sort();const tmax=hi(bars.map(b=>b.end_s),1)||1;const x0=170,w=950,h=22;
 svg.setAttribute("height",rows.length*(h+6)+40);
 rows.forEach((r,i)=>txt(r,4,20+i*(h+6)+15,svg));
 for(const b of bars){const i=rows.indexOf(b.agent+" ("+b.schedule+")");
  const x=x0+w*b.start_s/tmax,wd=Math.max(1,w*(b.end_s-b.start_s)/tmax);
  const r=el("rect",{x:x,y:20+i*(h+6),width:wd,height:h,fill:colour(b.category),stroke:"#fff"},svg);
  const tt=el("title",{},r);tt.textContent=b.task+" "+b.start_s.toFixed(1)+"–"+b.end_s.toFixed(1)+" s ("+b.category+")";
  if(wd>24)txt(b.task,x+2,20+i*(h+6)+15,svg,10);}
 const ax=20+rows.length*(h+6)+14;for(let k=0;k<=10;k++){txt((tmax*k/10).toFixed(0)+" s",x0+w*k/10-10,ax,svg,10);}
}
let view=null;
function bounds(){let xs=[],ys=[];for(const p of D.scene)for(const q of p.points){xs.push(q[0]);ys.push(q[1]);}
 for(const f of D.frames){xs.push(f.base[0]);ys.push(f.base[1]);for(const o of f.operator){xs.push(o[0]);ys.push(o[1]);}}
 if(!xs.length){xs=[0,1];ys=[0,1];}
 const pad=0.3+Math.max(0,hi(D.frames.map(f=>f.arm_reach_m),0));
 const x0=lo(xs,0)-pad,x1=hi(xs,1)+pad,y0=lo(ys,0)-pad,y1=hi(ys,1)+pad;
 const s=Math.min(780/(x1-x0),540/(y1-y0));return {s:s,x0:x0,y1:y1};}
function P(x,y){return [10+(x-view.x0)*view.s,10+(view.y1-y)*view.s];}
function drawTop(){const svg=document.getElementById("top");view=bounds();
 for(const p of D.scene){const pts=p.points.map(q=>P(q[0],q[1]).join(",")).join(" ");
  el(p.closed?"polygon":"polyline",{points:pts,fill:"none",stroke:p.color,"stroke-width":1.2},svg);}
 const g=el("g",{id:"dynamic"},svg);
 const reach=el("circle",{id:"reach",r:1,fill:"rgba(0,114,178,0.08)",stroke:"#0072b2","stroke-dasharray":"4 3"},g);
 const base=el("polygon",{id:"base",points:"14,0 -10,-9 -10,9",fill:"#0072b2"},g);
 const tcp=el("circle",{id:"tcp",r:4,fill:"#009e73"},g);
 const op=el("g",{id:"operator"},g);
 const slider=document.getElementById("slider");slider.max=Math.max(0,D.frames.length-1);
 function show(i){const f=D.frames[i];if(!f)return;const [bx,by]=P(f.base[0],f.base[1]);
  base.setAttribute("transform","translate("+bx.toFixed(2)+","+by.toFixed(2)+") rotate("+(-f.base[2]*180/Math.PI).toFixed(2)+")");
  base.setAttribute("fill",f.stopped?"#cc0000":"#0072b2");
  reach.setAttribute("cx",bx);reach.setAttribute("cy",by);reach.setAttribute("r",f.arm_reach_m*view.s);
  const [tx,ty]=P(f.tcp[0],f.tcp[1]);tcp.setAttribute("cx",tx);tcp.setAttribute("cy",ty);
  while(op.firstChild)op.removeChild(op.firstChild);
  const caps=f.operator_capsules||[];
  for(const c of caps){const [ax,ay]=P(c[0],c[1]),[bx2,by2]=P(c[2],c[3]);
   el("line",{x1:ax,y1:ay,x2:bx2,y2:by2,stroke:"#cc79a7","stroke-opacity":0.6,"stroke-width":Math.max(2,2*c[4]*view.s),"stroke-linecap":"round"},op);}
  if(!caps.length)for(const o of f.operator){const [ox,oy]=P(o[0],o[1]);el("circle",{cx:ox,cy:oy,r:4,fill:"#cc79a7"},op);}
  document.getElementById("time").textContent="t = "+f.t.toFixed(2)+" s";
  document.getElementById("status").textContent=f.status;
  for(const c of document.querySelectorAll(".cursor")){const x=c.__x(f.t);c.setAttribute("x1",x);c.setAttribute("x2",x);}}
 slider.addEventListener("input",()=>show(+slider.value));show(0);}
function drawPlots(){const div=document.getElementById("plots");const PAL=["#0072b2","#d55e00","#009e73","#cc79a7","#e69f00"];
 for(const p of D.plots){const svg=el("svg",{width:1150,height:240},div);txt(p.title+" ["+p.unit+"]",60,16,svg,13);
  let ts=[],vs=[];for(const [,pts] of p.series)for(const q of pts){ts.push(q[0]);vs.push(q[1]);}
  if(!ts.length)continue;const t0=lo(ts,0),t1=hi(ts,1)||1,v0=Math.min(0,lo(vs,0)),v1=hi(vs,1)||1;
  const X=t=>60+1060*(t-t0)/((t1-t0)||1),Y=v=>220-190*(v-v0)/((v1-v0)||1);
  const dec=Math.min(6,Math.max(0,2-Math.floor(Math.log10(Math.max(1e-12,v1-v0)))));
  for(let k=0;k<=4;k++){const v=v0+(v1-v0)*k/4;txt(v.toFixed(dec),4,Y(v)+4,svg,10);el("line",{x1:60,x2:1120,y1:Y(v),y2:Y(v),stroke:"#eee"},svg);}
  p.series.forEach(([name,pts],i)=>{el("polyline",{points:pts.map(q=>X(q[0]).toFixed(1)+","+Y(q[1]).toFixed(1)).join(" "),fill:"none",stroke:PAL[i%5],"stroke-width":1.5},svg);
   txt(name,70+i*220,34,svg,11).setAttribute("fill",PAL[i%5]);});
  const c=el("line",{class:"cursor",y1:20,y2:220,stroke:"#333","stroke-dasharray":"3 3"},svg);c.__x=X;}}
function drawMarkers(){const t=document.getElementById("markers");if(!D.markers.length){t.insertRow().insertCell().textContent="none";return;}
 const keys=Object.keys(D.markers[0]);const h=t.insertRow();for(const k of keys){const c=document.createElement("th");c.textContent=k;h.appendChild(c);}
 for(const m of D.markers){const r=t.insertRow();for(const k of keys){const v=m[k];r.insertCell().textContent=typeof v==="number"?(Number.isInteger(v)?String(v):v.toFixed(4)):JSON.stringify(v);}}}
drawSummary();drawGantt();drawPlots();drawTop();drawMarkers();
document.getElementById("settings").textContent=JSON.stringify(D.settings,null,2);
if(location.hash==="#selftest"){const s=document.getElementById("slider");const b=document.getElementById("base");
 const before=b.getAttribute("transform");s.value=s.max;s.dispatchEvent(new Event("input"));
 const after=b.getAttribute("transform");const moved=D.frames.length<2||before!==after;
 document.body.dataset.operatorCapsules=String(document.querySelectorAll("#operator line").length);
 document.body.dataset.selftest=(moved&&errors.length===0)?"pass":"fail";
 document.body.dataset.frames=String(D.frames.length);}
</script></body></html>
"##;

/// `s` as HTML text or a quoted attribute value: no tag, entity or quote.
fn escape_html(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// JSON for the inside of a `<script>` element: `<`, `>` and `&` only occur
/// inside JSON strings, where `\u003c`, `\u003e`, `\u0026` mean the same, so
/// the text holds no `</script>`, `<!--` or `<script` the HTML parser would act on.
fn script_safe_json(value: &impl Serialize) -> Result<String, serde_json::Error> {
    let json = serde_json::to_string(value)?;
    let mut out = String::with_capacity(json.len());
    for c in json.chars() {
        match c {
            '<' => out.push_str("\\u003c"),
            '>' => out.push_str("\\u003e"),
            '&' => out.push_str("\\u0026"),
            c => out.push(c),
        }
    }
    Ok(out)
}

/// The report with every number that cannot be drawn (not finite, or beyond
/// ±10¹² as in [`crate::plot::plottable`]) left out — whole bars and frames,
/// single points — and how many values were left out.
fn drawable_report(report: &RunReport) -> (RunReport, usize) {
    use crate::plot::plottable;
    let mut r = report.clone();
    let mut dropped = 0;
    let mut keep = |ok: bool| {
        dropped += usize::from(!ok);
        ok
    };
    r.gantt.retain(|b| keep(plottable(b.start_s) && plottable(b.end_s)));
    for p in &mut r.scene {
        p.points.retain(|q| keep(q.iter().all(|v| plottable(*v))));
    }
    r.frames.retain(|f| {
        keep(plottable(f.t) && plottable(f.arm_reach_m) && f.base.iter().chain(&f.tcp).all(|v| plottable(*v)))
    });
    for f in &mut r.frames {
        f.operator.retain(|q| keep(q.iter().all(|v| plottable(*v))));
        f.operator_capsules.retain(|c| keep(c.iter().all(|v| plottable(*v))));
    }
    for p in &mut r.plots {
        for (_, pts) in &mut p.series {
            pts.retain(|q| keep(q.iter().all(|v| plottable(*v))));
        }
    }
    if dropped > 0 {
        r.summary.push((
            "left out of this report".into(),
            format!("{dropped} values not finite or beyond ±1e12 (bars, frames or points)"),
        ));
    }
    (r, dropped)
}

/// The report as one HTML document. Strings are escaped for their context
/// and numbers that cannot be drawn are left out (the summary says how many).
pub fn render_html(report: &RunReport) -> Result<String, serde_json::Error> {
    let (drawable, _) = drawable_report(report);
    let data = script_safe_json(&drawable)?;
    Ok(TEMPLATE.replace("__TITLE__", &escape_html(&report.title)).replace("__DATA__", &data))
}

/// Writes the report to `path`.
pub fn write_html(path: &Path, report: &RunReport) -> std::io::Result<()> {
    let html = render_html(report).map_err(std::io::Error::other)?;
    std::fs::write(path, html)
}

/// Reads the data back out of a report written by [`write_html`].
pub fn read_html(html: &str) -> Option<RunReport> {
    let start = html.find("<script type=\"application/json\" id=\"data\">")? + 42;
    let end = start + html[start..].find("</script>")?;
    serde_json::from_str(&html[start..end]).ok()
}

/// A small report with every section filled, for tests and examples.
#[doc(hidden)]
pub fn sample_report() -> RunReport {
    tests_support::sample()
}

/// [`sample_report`] with input strings that try to inject markup or break
/// the page (`</script>`, `<!--<script>`, quotes, `__proto__`) in every
/// place a string from a file reaches, and values that cannot be drawn
/// (NaN, ±inf, ±1e308) in bars, frames, points and plots: 9 values.
#[doc(hidden)]
pub fn hostile_sample_report() -> RunReport {
    tests_support::hostile()
}

mod tests_support {
    use super::*;

    /// A string that ends the script element, opens a new one that marks the
    /// page, and starts a comment that would swallow the page's own script.
    pub const EVIL: &str = "</script><script>document.body.dataset.injected='1'</script><!--<script>\"'&amp;<img src=x onerror=\"document.body.dataset.injected=2\">";

    pub fn hostile() -> RunReport {
        let mut r = sample();
        r.title = EVIL.into();
        r.summary.push((EVIL.into(), EVIL.into()));
        r.gantt[0].task = EVIL.into();
        r.gantt[0].agent = format!("robot\"><img src=x onerror=\"document.body.dataset.injected=3\">{EVIL}");
        r.gantt[1].category = "__proto__".into();
        r.gantt.push(GanttBar { end_s: f64::INFINITY, ..r.gantt[0].clone() });
        r.gantt.push(GanttBar { start_s: f64::NAN, ..r.gantt[0].clone() });
        r.scene[0].label = EVIL.into();
        r.scene[0].color = "red\" onload=\"document.body.dataset.injected=4".into();
        r.scene[0].points.push([1e308, 0.0]);
        r.frames[3].status = EVIL.into();
        r.frames[5].base[0] = f64::NAN;
        r.frames[6].t = f64::INFINITY;
        r.frames[7].tcp[1] = -1e308;
        r.frames[8].operator.push([f64::NEG_INFINITY, 0.0]);
        r.plots[0].title = EVIL.into();
        r.plots[0].unit = EVIL.into();
        r.plots[0].series[0].0 = EVIL.into();
        r.plots[0].series[0].1[2][1] = 1e308;
        r.plots[0].series[1].1[4][0] = f64::NAN;
        r.markers = vec![serde_json::json!({"id": EVIL, EVIL: 1, "error_m": 1e300})];
        r.settings = serde_json::json!({"zone": EVIL, EVIL: [EVIL]});
        r
    }

    pub fn sample() -> RunReport {
        let frames = (0..50)
            .map(|k| {
                let t = k as f64 * 0.2;
                Frame {
                    t,
                    base: [t * 0.2, 0.5 * (t * 0.3).sin(), 0.3 * t],
                    arm_reach_m: 0.855,
                    tcp: [t * 0.2 + 0.4, 0.2],
                    operator: vec![[2.0, 1.0 - 0.05 * t], [2.1, 1.2 - 0.05 * t]],
                    operator_capsules: vec![[2.0, 0.9 - 0.05 * t, 2.0, 1.1 - 0.05 * t, 0.12]],
                    stopped: k % 17 == 0,
                    status: format!("task D{}", 1 + k / 10),
                }
            })
            .collect();
        RunReport {
            title: "Test run </script> & co".into(),
            summary: vec![("planned makespan".into(), "120.0 s".into())],
            gantt: vec![
                GanttBar {
                    agent: "robot".into(),
                    task: "D1".into(),
                    start_s: 0.0,
                    end_s: 40.0,
                    schedule: "planned".into(),
                    category: "unshared".into(),
                },
                GanttBar {
                    agent: "robot".into(),
                    task: "D1".into(),
                    start_s: 0.0,
                    end_s: 45.0,
                    schedule: "executed".into(),
                    category: "shared".into(),
                },
            ],
            scene: vec![Polyline {
                label: "table".into(),
                points: vec![[1.0, 0.0], [2.6, 0.0], [2.6, 1.0], [1.0, 1.0]],
                color: "#444".into(),
                closed: true,
            }],
            frames,
            plots: vec![TimePlot {
                title: "Separation".into(),
                unit: "m".into(),
                series: vec![
                    ("separation".into(), (0..50).map(|k| [k as f64 * 0.2, 1.5 - k as f64 * 0.02]).collect()),
                    ("SSM protective distance".into(), (0..50).map(|k| [k as f64 * 0.2, 0.6]).collect()),
                ],
            }],
            markers: vec![serde_json::json!({"t": 1.0, "id": 7, "error_m": 0.004})],
            settings: serde_json::json!({"seed": 1, "rho": 0.33}),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tests_support::{hostile, sample};

    #[test]
    fn html_is_self_contained_and_round_trips() {
        let r = sample();
        let html = render_html(&r).unwrap();
        assert!(
            !html.contains("http://") || html.matches("http://").all(|_| html.contains("http://www.w3.org/2000/svg"))
        );
        assert!(!html.contains("https://"));
        assert!(!html.contains("<script src"));
        assert!(html.contains("Test run &lt;/script&gt; &amp; co"));
        let back = read_html(&html).unwrap();
        assert_eq!(back, r);
    }

    fn data_block(html: &str) -> &str {
        let start = html.find("<script type=\"application/json\" id=\"data\">").unwrap() + 42;
        &html[start..start + html[start..].find("</script>").unwrap()]
    }

    #[test]
    fn strings_from_input_cannot_reach_the_page_as_markup() {
        let r = hostile();
        let html = render_html(&r).unwrap();
        // The template's three script elements and nothing else.
        assert_eq!(html.matches("<script").count(), 3, "{html}");
        assert_eq!(html.matches("</script>").count(), 3);
        assert!(!html.contains("<img") && !html.contains("<!--"));
        let data = data_block(&html);
        assert!(!data.contains(['<', '>', '&']), "{data}");
        // The title, in <title> and <h1>, as text.
        assert_eq!(html.matches("&lt;/script&gt;&lt;script&gt;document.body.dataset.injected=&#39;1&#39;").count(), 2);
        // Every string survives unchanged in the data.
        let back = read_html(&html).unwrap();
        assert_eq!(back.gantt[0].task, tests_support::EVIL);
        assert_eq!(back.frames[3].status, tests_support::EVIL);
        assert_eq!(back.settings, r.settings);
        assert_eq!(back.markers, r.markers);
    }

    #[test]
    fn values_that_cannot_be_drawn_are_left_out_and_counted() {
        let r = hostile();
        let (d, dropped) = drawable_report(&r);
        // Two bars, one scene point, three frames, one operator point, two plot points.
        assert_eq!(dropped, 9);
        assert_eq!(d.gantt.len(), 2);
        assert_eq!(d.frames.len(), r.frames.len() - 3);
        assert_eq!(d.scene[0].points.len(), 4);
        assert_eq!(d.plots[0].series[0].1.len(), 49);
        assert_eq!(d.plots[0].series[1].1.len(), 49);
        let html = render_html(&r).unwrap();
        assert!(!data_block(&html).contains("null"), "non-finite numbers became null");
        let back = read_html(&html).unwrap();
        assert_eq!(back, d);
        assert!(back.summary.iter().any(|(k, v)| k == "left out of this report" && v.starts_with("9 values")));
        // A report with nothing to leave out says nothing about it.
        assert_eq!(drawable_report(&sample()), (sample(), 0));
    }
}
