//! TANDEM3D's objects: YCB household objects as the V-HACD convex decompositions the thesis used
//! (`assets/ycb-objects/`, from pybullet-object-models), each part a convex hull, the parts'
//! surfaces one parry3d triangle mesh. The URDF's collision origin and mesh scale are applied, then the object is
//! set upright on the table: its footprint centred on the origin, its lowest point at z = 0.

use anyhow::{Context, Result, bail};
use parry3d::math::{Rot3, Vec3};
use parry3d::shape::{ConvexPolyhedron, TriMesh};
use std::path::Path;

/// Metres: an object of the table top is within 10 m of its frame, and never NaN.
const MAX_COORDINATE_M: f32 = 10.0;

/// Parts past this are refused (the largest decomposition shipped has 33).
const MAX_PARTS: usize = 256;

/// Vertices past this are refused (the largest shipped has 658).
const MAX_VERTICES: usize = 100_000;

/// Embeds YCB objects of `assets/ycb-objects/` by folder name.
macro_rules! ycb {
    ($($name:literal),* $(,)?) => {
        [$(($name,
            include_str!(concat!("../../../assets/ycb-objects/", $name, "/collision_vhacd.obj")),
            include_str!(concat!("../../../assets/ycb-objects/", $name, "/model.urdf")))),*]
    };
}
pub(crate) use ycb;

/// The ten objects of `--task tandem3d`: the mustard bottle and the power drill the thesis names,
/// and eight more covering convex (cans, box, pear, strawberry) and concave (banana, hammer,
/// clamp) shapes from 5 to 25 cm.
const PAPER_SET: [(&str, &str, &str); 10] = ycb![
    "YcbMustardBottle",
    "YcbPowerDrill",
    "YcbBanana",
    "YcbChipsCan",
    "YcbCrackerBox",
    "YcbHammer",
    "YcbMediumClamp",
    "YcbPear",
    "YcbStrawberry",
    "YcbTomatoSoupCan",
];

/// An object in its resting frame (metres): upright, footprint centred on the origin, on z = 0.
#[derive(Clone)]
pub struct Object3 {
    pub name: String,
    /// The convex parts, in the resting frame.
    pub hulls: Vec<ConvexPolyhedron>,
    /// The parts' surfaces as one triangle mesh, for the finger's exact gap (`gap.rs`: parry's
    /// GJK against a polyhedron misreads some). A finger that never enters a part never meets a
    /// face inside another.
    pub surface: std::sync::Arc<TriMesh>,
    /// Each part's face planes (outward normal, offset), for telling inside from outside.
    planes: Vec<Vec<(Vec3, f32)>>,
    /// Extent along x, y, z.
    pub size: Vec3,
}

impl std::fmt::Debug for Object3 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Object3").field("name", &self.name).field("parts", &self.hulls.len()).finish()
    }
}

/// Where the collision mesh sits in the URDF's link frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionOrigin {
    pub xyz: [f32; 3],
    /// Fixed-axis roll, pitch, yaw (URDF's convention).
    pub rpy: [f32; 3],
    pub scale: [f32; 3],
}

impl Default for CollisionOrigin {
    fn default() -> Self {
        CollisionOrigin { xyz: [0.0; 3], rpy: [0.0; 3], scale: [1.0; 3] }
    }
}

impl Object3 {
    /// The ten built-in objects.
    pub fn paper_set() -> Vec<Object3> {
        built_in(&PAPER_SET)
    }
}

/// Built-in YCB objects: `(folder, obj text, urdf text)` as [`ycb!`] embeds them.
pub(crate) fn built_in(set: &[(&str, &str, &str)]) -> Vec<Object3> {
    set.iter()
        .map(|(name, obj, urdf)| {
            let origin = format!("assets/ycb-objects/{name}");
            let placement = parse_urdf(urdf, &format!("{origin}/model.urdf")).expect("the built-in URDFs parse");
            Object3::parse(name.trim_start_matches("Ycb"), obj, &format!("{origin}/collision_vhacd.obj"), placement)
                .expect("the built-in objects parse")
        })
        .collect()
}

impl Object3 {
    /// An object from a folder holding `collision_vhacd.obj` and, optionally, `model.urdf`.
    pub fn from_dir(dir: &Path) -> Result<Object3> {
        let obj = dir.join("collision_vhacd.obj");
        let text = std::fs::read_to_string(&obj).with_context(|| format!("reading {}", obj.display()))?;
        let urdf = dir.join("model.urdf");
        let placement = match std::fs::read_to_string(&urdf) {
            Ok(u) => parse_urdf(&u, &urdf.display().to_string())?,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => CollisionOrigin::default(),
            Err(e) => return Err(e).with_context(|| format!("reading {}", urdf.display())),
        };
        let name = dir.file_name().unwrap_or_default().to_string_lossy();
        Object3::parse(name.trim_start_matches("Ycb"), &text, &obj.display().to_string(), placement)
    }

    /// Parses a convex decomposition: the vertices each `o` group's faces use are one convex
    /// part (a mesh without faces is one part of all its vertices). `origin` names the text in
    /// errors (`file:line`).
    pub fn parse(name: &str, text: &str, origin: &str, placement: CollisionOrigin) -> Result<Object3> {
        let rotation =
            Rot3::from_euler(parry3d::glamx::EulerRot::ZYX, placement.rpy[2], placement.rpy[1], placement.rpy[0]);
        let mut vertices: Vec<Vec3> = Vec::new();
        // Each group: the line that opened it, the vertex indices its faces use.
        let mut groups: Vec<(usize, Vec<usize>)> = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let at = || format!("{origin}:{}", i + 1);
            let mut words = line.split_whitespace();
            match words.next() {
                Some("o") => {
                    if groups.len() == MAX_PARTS {
                        bail!("{}: more than {MAX_PARTS} parts", at());
                    }
                    groups.push((i + 1, Vec::new()));
                }
                Some("v") => {
                    let v: Vec<f32> = words.take(3).map(str::parse).collect::<Result<_, _>>().with_context(at)?;
                    if v.len() < 3 {
                        bail!("{}: a vertex needs x y z", at());
                    }
                    if let Some(bad) = v.iter().find(|x| !(x.is_finite() && x.abs() <= MAX_COORDINATE_M)) {
                        bail!("{}: vertex coordinate {bad} is not within ±{MAX_COORDINATE_M} m", at());
                    }
                    if vertices.len() == MAX_VERTICES {
                        bail!("{}: more than {MAX_VERTICES} vertices", at());
                    }
                    let scaled = Vec3::new(v[0], v[1], v[2]) * Vec3::from(placement.scale);
                    vertices.push(rotation * scaled + Vec3::from(placement.xyz));
                }
                Some("f") => {
                    if groups.is_empty() {
                        groups.push((i + 1, Vec::new()));
                    }
                    let group = &mut groups.last_mut().expect("a group").1;
                    for word in words {
                        // `a`, `a/t`, `a//n` or `a/t/n`; negative indices count back from the last vertex.
                        let index: i64 = word.split('/').next().unwrap_or("").parse().with_context(at)?;
                        let resolved = if index < 0 { vertices.len() as i64 + index } else { index - 1 };
                        if !(0..vertices.len() as i64).contains(&resolved) {
                            bail!("{}: face vertex {index} does not exist ({} vertices so far)", at(), vertices.len());
                        }
                        group.push(resolved as usize);
                    }
                }
                _ => {}
            }
        }
        if vertices.is_empty() {
            bail!("{origin}: no vertices");
        }
        groups.retain(|(_, used)| !used.is_empty());
        if groups.is_empty() {
            let line = text.lines().position(|l| l.starts_with("o ")).map_or(1, |k| k + 1);
            groups.push((line, (0..vertices.len()).collect()));
        }
        let parts: Vec<(usize, Vec<Vec3>)> =
            groups.into_iter().map(|(line, used)| (line, used.into_iter().map(|k| vertices[k]).collect())).collect();
        Object3::from_parts(name, &parts, origin)
    }

    /// An object of convex parts, each the hull of its points (with the line that gave them, for
    /// errors naming `origin:line`), set upright on the table with its footprint centred.
    pub fn from_parts(name: &str, parts: &[(usize, Vec<Vec3>)], origin: &str) -> Result<Object3> {
        let (lo, hi) = parts
            .iter()
            .flat_map(|(_, p)| p)
            .fold((Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        // Upright on the table, its footprint centred.
        let shift = Vec3::new(-(lo.x + hi.x) / 2.0, -(lo.y + hi.y) / 2.0, -lo.z);
        let mut hulls = Vec::with_capacity(parts.len());
        for (line, points) in parts {
            let points: Vec<Vec3> = points.iter().map(|p| *p + shift).collect();
            let flat = || format!("{origin}:{line}: the part's {} vertices span no volume", points.len());
            let hull = ConvexPolyhedron::from_convex_hull(&points).with_context(flat)?;
            let extent = hull.local_aabb().extents();
            if extent.min_element() < 1e-5 {
                bail!(flat());
            }
            hulls.push(hull);
        }
        let (mut vertices, mut triangles, mut planes) = (Vec::new(), Vec::new(), Vec::with_capacity(hulls.len()));
        for hull in &hulls {
            let (points, faces) = hull.to_trimesh();
            let centroid = points.iter().copied().sum::<Vec3>() / points.len() as f32;
            let base = vertices.len() as u32;
            let mut hull_planes = Vec::with_capacity(faces.len());
            for [a, b, c] in faces {
                let (pa, pb, pc) = (points[a as usize], points[b as usize], points[c as usize]);
                let Some(normal) = (pb - pa).cross(pc - pa).try_normalize() else { continue };
                // Outward: away from the hull's inside, whatever the winding.
                let normal = if normal.dot(centroid - pa) > 0.0 { -normal } else { normal };
                hull_planes.push((normal, normal.dot(pa)));
                triangles.push([base + a, base + b, base + c]);
            }
            vertices.extend(points);
            planes.push(hull_planes);
        }
        let mesh = TriMesh::new(vertices, triangles).with_context(|| format!("{origin}: no surface"))?;
        Ok(Object3 { name: name.to_owned(), hulls, surface: std::sync::Arc::new(mesh), planes, size: hi - lo })
    }

    /// Whether `local` (the resting frame) is inside one of the parts.
    pub fn contains(&self, local: Vec3) -> bool {
        self.planes.iter().any(|hull| hull.iter().all(|(normal, offset)| normal.dot(local) <= *offset))
    }

    /// The mean of the largest part's vertices (by bounding box): inside that part.
    pub fn largest_part_centre(&self) -> Vec3 {
        let volume = |h: &ConvexPolyhedron| h.local_aabb().extents().element_product();
        let largest = self.hulls.iter().max_by(|a, b| volume(a).total_cmp(&volume(b))).expect("an object has parts");
        largest.points().iter().copied().sum::<Vec3>() / largest.points().len() as f32
    }

    /// The object's height above the table.
    pub fn height(&self) -> f32 {
        self.size.z
    }

    /// The bounding box in the resting frame, for a quick test before a contact query.
    pub fn aabb(&self) -> parry3d::bounding_volume::Aabb {
        self.surface.local_aabb()
    }
}

/// The `<collision>` element's `<origin>` and `<mesh scale>` of a URDF (only these are read; the
/// rest of the file is the simulator's). Numbers are range-checked; errors name `file:line`.
pub fn parse_urdf(text: &str, origin: &str) -> Result<CollisionOrigin> {
    let Some(start) = text.find("<collision") else {
        bail!("{origin}: no <collision> element");
    };
    let end = text[start..].find("</collision>").map(|e| start + e).unwrap_or(text.len());
    let block = &text[start..end];
    let line_of = |offset: usize| text[..start + offset].matches('\n').count() + 1;
    let attribute = |tag: &str, name: &str| -> Result<Option<[f32; 3]>> {
        let Some(t) = block.find(&format!("<{tag}")) else { return Ok(None) };
        let element = &block[t..t + block[t..].find('>').unwrap_or(block.len() - t)];
        let key = format!(" {name}=\"");
        let Some(a) = element.find(&key) else { return Ok(None) };
        let value_start = a + key.len();
        let Some(len) = element[value_start..].find('"') else {
            bail!("{origin}:{}: {tag} {name}: unterminated value", line_of(t));
        };
        let words: Vec<&str> = element[value_start..value_start + len].split_whitespace().collect();
        let parsed: Vec<f32> = words
            .iter()
            .map(|w| w.parse::<f32>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{origin}:{}: {tag} {name}", line_of(t)))?;
        if parsed.len() != 3 {
            bail!("{origin}:{}: {tag} {name} needs three numbers, found {}", line_of(t), parsed.len());
        }
        if let Some(bad) = parsed.iter().find(|x| !(x.is_finite() && x.abs() <= MAX_COORDINATE_M)) {
            bail!("{origin}:{}: {tag} {name}: {bad} is not within ±{MAX_COORDINATE_M}", line_of(t));
        }
        Ok(Some([parsed[0], parsed[1], parsed[2]]))
    };
    let mut placement = CollisionOrigin::default();
    if let Some(xyz) = attribute("origin", "xyz")? {
        placement.xyz = xyz;
    }
    if let Some(rpy) = attribute("origin", "rpy")? {
        placement.rpy = rpy;
    }
    if let Some(scale) = attribute("mesh", "scale")? {
        if scale.iter().any(|s| *s <= 0.0) {
            bail!("{origin}: mesh scale {scale:?} must be positive");
        }
        placement.scale = scale;
    }
    Ok(placement)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ten_objects_stand_upright_on_the_table_with_their_real_sizes() {
        let set = Object3::paper_set();
        assert_eq!(set.len(), 10);
        let by_name = |n: &str| set.iter().find(|o| o.name == n).unwrap();
        for o in &set {
            let aabb = o.aabb();
            assert!(aabb.mins.z.abs() < 1e-5, "{}: rests on z = 0, not {}", o.name, aabb.mins.z);
            assert!((aabb.mins.x + aabb.maxs.x).abs() < 1e-4, "{}: centred in x", o.name);
            // Household objects: between 1 and 35 cm in every direction (the hammer is 33 cm long).
            assert!(o.size.max_element() < 0.35 && o.size.min_element() > 0.01, "{}: {:?}", o.name, o.size);
        }
        // The mustard bottle stands about 19 cm tall; the chips can is taller than it is wide.
        assert!((by_name("MustardBottle").height() - 0.19).abs() < 0.02, "{:?}", by_name("MustardBottle").size);
        let can = by_name("ChipsCan");
        assert!(can.height() > 2.0 * can.size.x, "{:?}", can.size);
        // Concave objects keep their decomposition: the clamp is many parts.
        assert!(by_name("MediumClamp").hulls.len() > 10);
    }

    #[test]
    fn the_urdf_collision_origin_rotates_and_scales_the_mesh() {
        let urdf = r#"<robot><link><visual><origin rpy="9 9 9" xyz="9 9 9"/></visual>
            <collision>
              <origin rpy="0 0 1.5707963" xyz="0 0 0.5"/>
              <geometry><mesh filename="collision_vhacd.obj" scale="2 1 1"/></geometry>
            </collision></link></robot>"#;
        let placement = parse_urdf(urdf, "m.urdf").unwrap();
        assert_eq!(placement.scale, [2.0, 1.0, 1.0]);
        assert_eq!(placement.xyz, [0.0, 0.0, 0.5]);
        // A 10 × 2 × 1 cm box, scaled to 20 cm along x, then turned a quarter about z: 20 cm along y.
        let obj = "o box\nv 0 0 0\nv 0.1 0 0\nv 0 0.02 0\nv 0.1 0.02 0\nv 0 0 0.01\nv 0.1 0 0.01\nv 0 0.02 0.01\nv 0.1 0.02 0.01\n";
        let o = Object3::parse("box", obj, "box.obj", placement).unwrap();
        assert!((o.size.y - 0.2).abs() < 1e-4 && (o.size.x - 0.02).abs() < 1e-4, "{:?}", o.size);
    }

    #[test]
    fn malformed_objects_and_urdfs_name_the_file_and_line() {
        let flat = "o flat\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n";
        let e = Object3::parse("x", flat, "flat.obj", CollisionOrigin::default()).unwrap_err();
        assert!(format!("{e:#}").contains("flat.obj:1"), "{e:#}");
        let nan = "o a\nv 0 0 NaN\n";
        let e = Object3::parse("x", nan, "nan.obj", CollisionOrigin::default()).unwrap_err();
        assert!(format!("{e:#}").contains("nan.obj:2"), "{e:#}");
        let e = Object3::parse("x", "# nothing\n", "empty.obj", CollisionOrigin::default()).unwrap_err();
        assert!(format!("{e:#}").contains("empty.obj: no vertices"), "{e:#}");
        let urdf = "<robot>\n<collision>\n<origin xyz=\"0 0\"/>\n</collision></robot>";
        let e = parse_urdf(urdf, "m.urdf").unwrap_err();
        assert!(format!("{e:#}").contains("m.urdf:3") && format!("{e:#}").contains("three numbers"), "{e:#}");
        let urdf = "<robot><collision><origin xyz=\"0 0 inf\"/></collision></robot>";
        assert!(parse_urdf(urdf, "m.urdf").is_err());
        let urdf = "<robot><collision><geometry><mesh scale=\"0 1 1\"/></geometry></collision></robot>";
        assert!(format!("{:#}", parse_urdf(urdf, "m.urdf").unwrap_err()).contains("positive"));
    }

    #[test]
    fn every_shipped_object_loads_from_its_folder() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/ycb-objects");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                let o = Object3::from_dir(&path).unwrap();
                assert!(!o.hulls.is_empty(), "{}", o.name);
                n += 1;
            }
        }
        assert_eq!(n, 15);
    }
}
