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
        const TAGS: [&str; 12] = [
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
        ];
        let mut vals: [Option<&str>; 12] = [None; 12];
        for (k, v) in tags {
            if let Some(i) = TAGS.iter().position(|&t| t == k) {
                vals[i] = Some(v);
            }
        }
        let [highway, area, service, oneway, junction, motorcar, motor_vehicle, vehicle, access, layer, bridge, tunnel] = vals;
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
        Some(WayInfo { class, link, oneway, layer, elevated })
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
}
