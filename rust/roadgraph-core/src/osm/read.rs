//! Reading `.osm.pbf` (the osmpbf crate) and the drivable-road filter.
//!
//! Only ways that pass [`RoadClass::from_tags`] are kept, with the nodes they reference; all
//! other data is skipped without decoding more than needed (osmpbf's indexed two-pass reader).

use crate::geom::FastMap;
use crate::{Error, Result};
use std::io::{Read, Seek};

/// A drivable road class (OSM `highway=*`), ordered from most to least important.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum RoadClass {
    Motorway,
    Trunk,
    Primary,
    Secondary,
    Tertiary,
    Unclassified,
    Residential,
    LivingStreet,
    /// `highway=road` (type unknown).
    Road,
    Service,
}

impl RoadClass {
    /// All classes, most important first.
    pub const ALL: [RoadClass; 10] = [
        RoadClass::Motorway,
        RoadClass::Trunk,
        RoadClass::Primary,
        RoadClass::Secondary,
        RoadClass::Tertiary,
        RoadClass::Unclassified,
        RoadClass::Residential,
        RoadClass::LivingStreet,
        RoadClass::Road,
        RoadClass::Service,
    ];

    /// The OSM `highway` value of this class (without `_link`).
    pub fn name(self) -> &'static str {
        match self {
            RoadClass::Motorway => "motorway",
            RoadClass::Trunk => "trunk",
            RoadClass::Primary => "primary",
            RoadClass::Secondary => "secondary",
            RoadClass::Tertiary => "tertiary",
            RoadClass::Unclassified => "unclassified",
            RoadClass::Residential => "residential",
            RoadClass::LivingStreet => "living_street",
            RoadClass::Road => "road",
            RoadClass::Service => "service",
        }
    }

    /// Class of a `highway=*` value; `None` for anything not drivable (footway, cycleway, path,
    /// steps, platform, pedestrian, track, bus_guideway, construction, proposed, ...).
    pub fn from_highway(v: &str) -> Option<RoadClass> {
        let base = v.strip_suffix("_link").unwrap_or(v);
        let c = match base {
            "motorway" => RoadClass::Motorway,
            "trunk" => RoadClass::Trunk,
            "primary" => RoadClass::Primary,
            "secondary" => RoadClass::Secondary,
            "tertiary" => RoadClass::Tertiary,
            _ if base != v => return None, // only the five classes above have links
            "unclassified" => RoadClass::Unclassified,
            "residential" => RoadClass::Residential,
            "living_street" => RoadClass::LivingStreet,
            "road" => RoadClass::Road,
            "service" => RoadClass::Service,
            _ => return None,
        };
        Some(c)
    }

    /// The drivable filter on a way's tags. Keeps `highway` = motorway ... tertiary (and their
    /// `_link`s), unclassified, residential, living_street, road, service; drops areas
    /// (`area=yes`), ways closed to motor vehicles (`motor_vehicle`/`motorcar`/`vehicle`/`access`
    /// = `no`, the most specific present tag decides) and, unless `minor_service`, the service
    /// roads that BEV road maps do not draw (`service` = parking_aisle, driveway, drive-through,
    /// emergency_access).
    pub fn from_tags<'a>(tags: impl IntoIterator<Item = (&'a str, &'a str)>, minor_service: bool) -> Option<WayInfo> {
        // the last value of each tag the filter reads, in the order of `TAGS`
        const TAGS: [&str; 14] = [
            "highway",
            "area",
            "service",
            "oneway",
            "junction",
            "motorcar",
            "motor_vehicle",
            "vehicle",
            "access",
            "layer",
            "bridge",
            "tunnel",
            "lanes",
            "width",
        ];
        let mut vals: [Option<&str>; 14] = [None; 14];
        for (k, v) in tags {
            if let Some(i) = TAGS.iter().position(|&t| t == k) {
                vals[i] = Some(v);
            }
        }
        let [highway, area, service, oneway, junction, motorcar, motor_vehicle, vehicle, access, layer, bridge, tunnel, lanes, width] =
            vals;
        let class = RoadClass::from_highway(highway?)?;
        if area == Some("yes") {
            return None;
        }
        if motorcar.or(motor_vehicle).or(vehicle).or(access) == Some("no") {
            return None;
        }
        if class == RoadClass::Service && !minor_service {
            if let Some("parking_aisle" | "driveway" | "drive-through" | "emergency_access") = service {
                return None;
            }
        }
        let link = highway.is_some_and(|h| h.ends_with("_link"));
        let oneway = match oneway {
            Some("yes" | "true" | "1") => 1,
            Some("-1" | "reverse") => -1,
            Some("no" | "false" | "0") => 0,
            _ if matches!(junction, Some("roundabout" | "circular")) => 1,
            _ if class == RoadClass::Motorway && !link => 1,
            _ => 0,
        };
        let yes = |v: Option<&str>| v.is_some_and(|v| v != "no");
        let elevated = yes(bridge) || yes(tunnel);
        let layer = match layer.and_then(|l| l.trim().parse::<i8>().ok()) {
            Some(l) => l,
            None if yes(bridge) => 1,
            None if yes(tunnel) => -1,
            None => 0,
        };
        let lanes = lanes.and_then(leading_number).filter(|&n| (1.0..=20.0).contains(&n)).map_or(0, |n| n as u8);
        // `width` in metres ("7", "7.5", "7 m"); other units are ignored
        let width_dm = width
            .filter(|w| w.trim_start().chars().all(|c| c.is_ascii_digit() || c == '.' || c == ' ' || c == 'm'))
            .and_then(leading_number)
            .filter(|&m| (1.0..=60.0).contains(&m))
            .map_or(0, |m| (m * 10.0).round() as u16);
        Some(WayInfo { class, link, oneway, layer, elevated, lanes, width_dm })
    }
}

/// The number a tag value starts with ("2", "2;3", "7.5 m"), if any.
fn leading_number(v: &str) -> Option<f32> {
    let t = v.trim();
    let end = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    t[..end].parse::<f32>().ok().filter(|x| x.is_finite())
}

/// Lane width (m) of the carriageway estimate from a `lanes` tag.
pub const LANE_M: f64 = 3.25;

impl WayInfo {
    /// The carriageway width of the way in metres: its `width` tag where present, else its
    /// `lanes` tag times [`LANE_M`], else its class default ([`RoadClass::default_width_m`]).
    pub fn carriageway_m(&self) -> f64 {
        if self.width_dm > 0 {
            return self.width_dm as f64 / 10.0;
        }
        if self.lanes > 0 {
            return self.lanes as f64 * LANE_M;
        }
        self.class.default_width_m(self.oneway != 0, self.link)
    }
}

impl RoadClass {
    /// A carriageway's usual width in metres for the class: two-way, or one-way (one
    /// carriageway of a dual road, or a one-way street); ramps (`*_link`) are narrower.
    pub fn default_width_m(self, oneway: bool, link: bool) -> f64 {
        if link {
            return if oneway { 4.5 } else { 6.0 };
        }
        let (two, one) = match self {
            RoadClass::Motorway => (15.0, 7.5),
            RoadClass::Trunk => (14.0, 7.0),
            RoadClass::Primary => (10.0, 6.5),
            RoadClass::Secondary => (8.5, 5.5),
            RoadClass::Tertiary => (7.0, 4.5),
            RoadClass::Unclassified | RoadClass::Residential | RoadClass::Road => (6.0, 4.0),
            RoadClass::LivingStreet => (5.0, 3.5),
            RoadClass::Service => (4.0, 3.0),
        };
        if oneway {
            one
        } else {
            two
        }
    }
}

/// What the network keeps of a drivable way's tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WayInfo {
    pub class: RoadClass,
    /// A `*_link` ramp.
    pub link: bool,
    /// +1: one-way along the node order, -1: against it, 0: both ways.
    pub oneway: i8,
    /// OSM `layer` (bridges default to 1, tunnels to -1).
    pub layer: i8,
    /// A bridge or a tunnel.
    pub elevated: bool,
    /// OSM `lanes` (0: not tagged).
    pub lanes: u8,
    /// OSM `width` in decimetres (0: not tagged, or not in metres).
    pub width_dm: u16,
}

/// Drivable ways and their node coordinates as read from the file, before projection.
pub(crate) struct RawRoads {
    pub ways: Vec<(WayInfo, Vec<i64>)>,
    /// OSM node id -> (lat, lon) in degrees.
    pub nodes: FastMap<i64, (f64, f64)>,
}

fn pbf_err(what: &str, e: osmpbf::Error) -> Error {
    use osmpbf::ErrorKind;
    let text = e.to_string();
    match e.into_kind() {
        ErrorKind::Io(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            Error::InvalidData(format!("{what}: not a valid OSM PBF file (truncated: {io})"))
        }
        ErrorKind::Io(io) => Error::Io(std::io::Error::new(io.kind(), format!("{what}: {io}"))),
        _ => Error::InvalidData(format!("{what}: not a valid OSM PBF file ({text})")),
    }
}

pub(super) fn read_raw<R: Read + Seek + Send>(reader: R, what: &str, minor_service: bool) -> Result<RawRoads> {
    let mut ir = osmpbf::IndexedReader::new(reader).map_err(|e| pbf_err(what, e))?;
    let mut ways = Vec::new();
    let mut nodes = FastMap::default();
    // Reading decodes untrusted bytes; a panic deep inside a decoder must not escape.
    let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        ir.read_ways_and_deps(
            |w| RoadClass::from_tags(w.tags(), minor_service).is_some(),
            |el| match el {
                osmpbf::Element::Way(w) => {
                    if let Some(info) = RoadClass::from_tags(w.tags(), minor_service) {
                        let refs: Vec<i64> = w.refs().collect();
                        // files with locations on ways (osmium add-locations-to-ways) may lack nodes
                        for (id, loc) in refs.iter().zip(w.node_locations()) {
                            nodes.entry(*id).or_insert((loc.lat(), loc.lon()));
                        }
                        ways.push((info, refs));
                    }
                }
                osmpbf::Element::Node(n) => {
                    nodes.insert(n.id(), (n.lat(), n.lon()));
                }
                osmpbf::Element::DenseNode(n) => {
                    nodes.insert(n.id(), (n.lat(), n.lon()));
                }
                osmpbf::Element::Relation(_) => {}
            },
        )
    }));
    match res {
        Ok(r) => r.map_err(|e| pbf_err(what, e))?,
        Err(_) => return Err(Error::InvalidData(format!("{what}: not a valid OSM PBF file (decoder failure)"))),
    }
    Ok(RawRoads { ways, nodes })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t<'a>(kv: &'a [(&'a str, &'a str)]) -> Option<WayInfo> {
        RoadClass::from_tags(kv.iter().copied(), false)
    }

    #[test]
    fn filter_keeps_drivable_and_drops_the_rest() {
        for h in [
            "motorway",
            "trunk_link",
            "primary",
            "secondary_link",
            "tertiary",
            "residential",
            "unclassified",
            "service",
            "living_street",
        ] {
            assert!(t(&[("highway", h)]).is_some(), "{h}");
        }
        for h in [
            "footway",
            "cycleway",
            "path",
            "steps",
            "platform",
            "pedestrian",
            "track",
            "residential_link",
            "construction",
            "bus_stop",
        ] {
            assert!(t(&[("highway", h)]).is_none(), "{h}");
        }
        assert!(t(&[("building", "yes")]).is_none());
        assert!(t(&[("highway", "service"), ("service", "parking_aisle")]).is_none());
        assert!(RoadClass::from_tags([("highway", "service"), ("service", "parking_aisle")], true).is_some());
        assert!(t(&[("highway", "residential"), ("area", "yes")]).is_none());
        assert!(t(&[("highway", "residential"), ("motor_vehicle", "no")]).is_none());
        assert!(t(&[("highway", "residential"), ("access", "no"), ("motor_vehicle", "yes")]).is_some());
    }

    #[test]
    fn oneway_and_layers() {
        assert_eq!(t(&[("highway", "primary"), ("oneway", "yes")]).unwrap().oneway, 1);
        assert_eq!(t(&[("highway", "primary"), ("oneway", "-1")]).unwrap().oneway, -1);
        assert_eq!(t(&[("highway", "primary"), ("junction", "roundabout")]).unwrap().oneway, 1);
        assert_eq!(t(&[("highway", "motorway")]).unwrap().oneway, 1);
        assert_eq!(t(&[("highway", "motorway_link")]).unwrap().oneway, 0);
        let b = t(&[("highway", "primary"), ("bridge", "yes")]).unwrap();
        assert!(b.elevated && b.layer == 1);
        assert_eq!(t(&[("highway", "primary"), ("tunnel", "yes"), ("layer", "-2")]).unwrap().layer, -2);
    }

    #[test]
    fn carriageway_widths_from_tags_and_classes() {
        let w = |kv: &[(&str, &str)]| t(kv).unwrap().carriageway_m();
        assert_eq!(w(&[("highway", "residential")]), 6.0);
        assert_eq!(w(&[("highway", "residential"), ("oneway", "yes")]), 4.0);
        assert_eq!(w(&[("highway", "primary"), ("lanes", "4")]), 4.0 * LANE_M);
        assert_eq!(w(&[("highway", "primary"), ("lanes", "2;3")]), 2.0 * LANE_M);
        assert_eq!(w(&[("highway", "primary"), ("lanes", "4"), ("width", "11.5")]), 11.5);
        assert_eq!(w(&[("highway", "primary"), ("width", "9 m")]), 9.0);
        assert_eq!(w(&[("highway", "primary"), ("width", "30'")]), 10.0); // feet: ignored
        assert_eq!(w(&[("highway", "motorway")]), 7.5); // one-way by default
        assert_eq!(w(&[("highway", "motorway_link")]), 6.0);
        assert_eq!(w(&[("highway", "service"), ("lanes", "banana")]), 4.0);
    }
}
