//! Loading a cell: the file read and checked, its references (the task
//! table, the planner's cell, the marker map, the camera, the spheres)
//! resolved, the zones placed.

use std::path::{Path, PathBuf};

use nalgebra::{Point2, Point3};
use recell_nav::Pose2;
use recell_plan::{CellSpec, Instance, TaskSpec};
use recell_sim::camera::SyntheticCamera;
use recell_vision::CameraModel;
use recell_vision::map::MarkerMap;
use recell_vision::noise::NoiseDraw;
use recell_vision::render::RenderOptions;

use super::validate::check_file;
use super::{BUNDLED_CAMERA, BUNDLED_CELL, BUNDLED_MARKERS, BUNDLED_PLAN_CELL, CellError, CellFile};

/// A zone resolved: planner index and world geometry.
#[derive(Debug, Clone)]
pub struct CellZone {
    /// The planner's id.
    pub id: String,
    /// Index in the plan instance's zones.
    pub plan_index: usize,
    /// Base parking pose (world).
    pub robot_station: Option<Pose2>,
    /// Arm target (pack frame).
    pub robot_target_in_pack: Option<Point3<f64>>,
    /// Operator spot (world).
    pub operator_spot: Option<Point2<f64>>,
    /// Operator hand target (pack frame).
    pub operator_target_in_pack: Option<Point3<f64>>,
}

/// A loaded, checked cell: the file, the planning instance, the marker map
/// and the camera model.
#[derive(Debug, Clone)]
pub struct Cell {
    /// The file as given (after defaults).
    pub file: CellFile,
    /// Where it came from.
    pub source: String,
    /// The planning problem.
    pub instance: Instance,
    /// Zones by planner index (`zones[i].plan_index == i`).
    pub zones: Vec<CellZone>,
    /// The table markers (pack frame).
    pub markers: MarkerMap,
    /// The marker camera's intrinsics.
    pub camera: CameraModel,
    /// The task table the instance was built from.
    pub task_specs: Vec<TaskSpec>,
    /// The planner's cell the instance was built from.
    pub plan_cell: CellSpec,
    /// The text of `robot.spheres` (read when the cell is loaded), if given.
    pub spheres_toml: Option<String>,
}

impl Cell {
    /// The bundled Chevrolet Bolt cell.
    pub fn bundled() -> Result<Cell, CellError> {
        Cell::from_toml_str(BUNDLED_CELL, "bundled:bolt_cell.toml", None)
    }

    /// Loads a cell file; relative paths in it are relative to its folder.
    pub fn load(path: &Path) -> Result<Cell, CellError> {
        let bytes = std::fs::read(path).map_err(|source| CellError::Io { path: path.display().to_string(), source })?;
        let text = recell_core::limits::utf8(&bytes)
            .map_err(|e| CellError::Parse { file: path.display().to_string(), message: e.to_string() })?;
        Cell::from_toml_str(text, &path.display().to_string(), path.parent())
    }

    /// Parses and checks a cell file.
    pub fn from_toml_str(text: &str, source: &str, dir: Option<&Path>) -> Result<Cell, CellError> {
        let file: CellFile =
            toml::from_str(text).map_err(|e| CellError::Parse { file: source.into(), message: e.to_string() })?;
        Cell::from_file(file, source, dir)
    }

    /// Checks a parsed cell file and resolves its references.
    pub fn from_file(file: CellFile, source: &str, dir: Option<&Path>) -> Result<Cell, CellError> {
        let field =
            |field: &str, message: String| CellError::Field { file: source.into(), field: field.into(), message };
        let read = |what: &str, name: &str| -> Result<(String, String), CellError> {
            let path = dir.map(|d| d.join(name)).unwrap_or_else(|| PathBuf::from(name));
            let bytes =
                std::fs::read(&path).map_err(|e| field(what, format!("cannot read {}: {e}", path.display())))?;
            let text =
                recell_core::limits::utf8(&bytes).map_err(|e| field(what, format!("{}: {e}", path.display())))?;
            Ok((text.to_string(), path.display().to_string()))
        };
        check_file(&file, &field)?;

        let mut origins = recell_plan::Origins::default();
        let tasks: Vec<TaskSpec> = if file.plan.tasks == "bundled" {
            recell_plan::bundled::bolt_tasks()
        } else {
            let path = dir.map(|d| d.join(&file.plan.tasks)).unwrap_or_else(|| PathBuf::from(&file.plan.tasks));
            let table = recell_plan::io::load_task_table(&path).map_err(|e| field("plan.tasks", e.to_string()))?;
            origins.tasks_file = table.source;
            origins.task_rows = table.rows;
            table.tasks
        };
        let plan_cell: CellSpec = if file.plan.cell == "bundled" {
            recell_plan::io::cell_from_toml_str("bundled", BUNDLED_PLAN_CELL)
                .map_err(|e| field("plan.cell", e.to_string()))?
        } else {
            let (text, name) = read("plan.cell", &file.plan.cell)?;
            recell_plan::io::cell_origins(&mut origins, &name, &text);
            recell_plan::io::cell_from_toml_str(&name, &text).map_err(|e| field("plan.cell", e.to_string()))?
        };
        let instance = Instance::new_located(&tasks, &plan_cell, &origins).map_err(|e| field("plan", e.to_string()))?;
        if instance.agents.iter().filter(|a| a.kind == recell_plan::AgentKind::Robot).count() != 1
            || instance.agents.iter().filter(|a| a.kind == recell_plan::AgentKind::Human).count() != 1
        {
            return Err(field("plan.cell", "the cell runs one operator and one robot".into()));
        }

        let mut zones: Vec<CellZone> = instance
            .zones
            .iter()
            .enumerate()
            .map(|(i, z)| CellZone {
                id: z.id.clone(),
                plan_index: i,
                robot_station: None,
                robot_target_in_pack: None,
                operator_spot: None,
                operator_target_in_pack: None,
            })
            .collect();
        for (k, z) in file.zones.iter().enumerate() {
            let Some(i) = instance.zones.iter().position(|p| p.id == z.id) else {
                return Err(field(&format!("zone[{k}].id"), format!("'{}' is not a zone of the plan", z.id)));
            };
            let cz = &mut zones[i];
            cz.robot_station = z.robot_station.map(|s| Pose2::new(s[0], s[1], s[2].to_radians()));
            cz.robot_target_in_pack = z.robot_target_m.map(|p| Point3::new(p[0], p[1], p[2]));
            cz.operator_spot = z.operator_spot.map(|p| Point2::new(p[0], p[1]));
            cz.operator_target_in_pack = z.operator_target_m.map(|p| Point3::new(p[0], p[1], p[2]));
        }
        // Every zone an agent may work in needs that agent's geometry.
        for t in &instance.tasks {
            let z = &zones[t.zone];
            if t.mode(recell_plan::AgentKind::Robot).is_some()
                && (z.robot_station.is_none() || z.robot_target_in_pack.is_none())
            {
                return Err(field(
                    "zone",
                    format!(
                        "task {} can be done by the robot in zone '{}', which has no robot_station/robot_target_m",
                        t.id, z.id
                    ),
                ));
            }
            if t.mode(recell_plan::AgentKind::Human).is_some()
                && (z.operator_spot.is_none() || z.operator_target_in_pack.is_none())
            {
                return Err(field(
                    "zone",
                    format!(
                        "task {} can be done by the operator in zone '{}', which has no operator_spot/operator_target_m",
                        t.id, z.id
                    ),
                ));
            }
        }

        let markers = if file.markers == "bundled" {
            MarkerMap::from_toml_str(BUNDLED_MARKERS).map_err(|e| field("markers", e.to_string()))?
        } else {
            let (text, path) = read("markers", &file.markers)?;
            MarkerMap::from_toml_str(&text).map_err(|e| field("markers", format!("{path}: {e}")))?
        };
        let camera = if file.robot.camera.model == "bundled" {
            CameraModel::from_toml_str(BUNDLED_CAMERA)
        } else {
            let (text, _) = read("robot.camera.model", &file.robot.camera.model)?;
            CameraModel::from_toml_str(&text)
        }
        .map_err(|e| field("robot.camera.model", e.to_string()))?;
        let spheres_toml = match &file.robot.spheres {
            Some(p) => Some(read("robot.spheres", &p.display().to_string())?.0),
            None => None,
        };
        Ok(Cell {
            file,
            source: source.into(),
            instance,
            zones,
            markers,
            camera,
            task_specs: tasks,
            plan_cell,
            spheres_toml,
        })
    }

    /// The same cell with only the first `n` tasks of the table (their
    /// precedences among themselves kept): a shorter job for tests and sweeps.
    pub fn with_first_tasks(&self, n: usize) -> Result<Cell, CellError> {
        let keep: Vec<TaskSpec> = self.task_specs.iter().take(n).cloned().collect();
        let ids: Vec<String> = keep.iter().map(|t| t.id.clone()).collect();
        let tasks: Vec<TaskSpec> = keep
            .into_iter()
            .map(|mut t| {
                t.predecessors.retain(|p| ids.contains(p));
                t
            })
            .collect();
        let instance = Instance::new(&tasks, &self.plan_cell).map_err(|e| CellError::Field {
            file: self.source.clone(),
            field: "plan".into(),
            message: e.to_string(),
        })?;
        Ok(Cell { instance, task_specs: tasks, ..self.clone() })
    }

    /// The arm's home pose, rad, without the locked joint (the chain the
    /// executive drives).
    pub fn arm_home(&self) -> Result<Vec<f64>, CellError> {
        let r = &self.file.robot;
        let arm: recell_kin::Robot = r.arm.parse().map_err(|e: recell_kin::KinError| CellError::Field {
            file: self.source.clone(),
            field: "robot.arm".into(),
            message: e.to_string(),
        })?;
        let mut q = arm.home();
        if r.lock_joint > 0 {
            q.remove(r.lock_joint - 1);
        }
        Ok(q)
    }

    /// The simulated marker camera as the cell file sets it up (pose, blur,
    /// noise), its image noise drawn from `seed`.
    pub fn marker_camera(&self, seed: u64) -> SyntheticCamera {
        let c = &self.file.robot.camera;
        SyntheticCamera {
            model: self.camera,
            base_from_camera: self.base_from_camera(),
            map: self.markers.clone(),
            world_from_pack: self.world_from_pack(),
            options: RenderOptions {
                blur_sigma_px: c.blur_px,
                noise_sigma: c.noise,
                light_gradient: 0.2,
                seed,
                // The cell renders a full image per localisation: the
                // table draws the same noise law in a fifth of the time.
                noise_draw: NoiseDraw::Table,
                ..RenderOptions::default()
            },
            margin_cells: 1.5,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_file_that_is_not_utf8_is_a_parse_error_naming_the_line() {
        let p = std::env::temp_dir().join(format!("recell-cell-latin1-{}.toml", std::process::id()));
        std::fs::write(&p, b"name = \"Bolt\"\ndescription = \"caf\xe9\"\n").unwrap();
        let e = Cell::load(&p).unwrap_err();
        assert!(matches!(e, CellError::Parse { .. }), "{e}");
        assert!(e.to_string().contains("line 2") && e.to_string().contains("UTF-8"), "{e}");
        std::fs::remove_file(&p).ok();
    }
}
