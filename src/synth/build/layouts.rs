//! The layout templates: which support set each pose family is built with, and which
//! templates are held out of training.

/// The kinds of support set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Floor,
    Rug,
    Counter,
    Cabinet,
    Table,
    CounterUnderHand,
    WallAtHand,
    LeanWall,
    LeanDoor,
    LeanWardrobe,
    Chair,
    Armchair,
    Stool,
    Sofa,
    BedEdge,
    Toilet,
    Bench,
    LieBed,
    LieSofa,
    /// A real seat from a furniture folder (`synth::real`).
    RealSeat,
    /// A real bed from a furniture folder.
    RealBed,
}

/// Whether a layout puts the body on real furniture (and so needs a furniture folder).
pub(crate) fn is_real(spec: &LayoutSpec) -> bool {
    matches!(spec.kind, Kind::RealSeat | Kind::RealBed)
}

/// A scene layout template: a support set for one family.
#[derive(Debug, Clone, PartialEq)]
pub struct LayoutSpec {
    /// The template's name.
    pub name: &'static str,
    /// The family it serves.
    pub family: &'static str,
    /// Whether it is held out of training.
    pub held_out: bool,
    /// Whether it has a backrest (reclined sitting poses need one).
    pub backrest: bool,
    /// What it builds.
    pub description: &'static str,
    pub(crate) kind: Kind,
}

const fn layout(
    name: &'static str,
    family: &'static str,
    kind: Kind,
    held_out: bool,
    backrest: bool,
    description: &'static str,
) -> LayoutSpec {
    LayoutSpec { name, family, held_out, backrest, description, kind }
}

/// The layout templates, in id order (the `layout` ids of a dataset).
pub const LAYOUTS: [LayoutSpec; 30] = [
    layout("stand_floor", "standing", Kind::Floor, false, false, "floor under the feet"),
    layout("stand_rug", "standing", Kind::Rug, false, false, "a rug (1-2.5 cm) under the feet"),
    layout(
        "stand_counter",
        "standing",
        Kind::Counter,
        false,
        false,
        "a kitchen counter 0-10 cm in front of the body",
    ),
    layout(
        "stand_cabinet",
        "standing",
        Kind::Cabinet,
        true,
        false,
        "a cabinet 0-8 cm beside the body",
    ),
    layout("walk_floor", "walking", Kind::Floor, false, false, "floor under the feet"),
    layout("walk_rug", "walking", Kind::Rug, true, false, "a rug under the feet"),
    layout(
        "reach_table",
        "reaching",
        Kind::Table,
        false,
        false,
        "a table top under the reaching hand",
    ),
    layout(
        "reach_counter",
        "reaching",
        Kind::CounterUnderHand,
        false,
        false,
        "a counter top under the reaching hand",
    ),
    layout(
        "reach_wall",
        "reaching",
        Kind::WallAtHand,
        true,
        false,
        "a wall at the reaching fingertips",
    ),
    layout("lean_wall", "leaning", Kind::LeanWall, false, false, "a wall at the back"),
    layout("lean_door", "leaning", Kind::LeanDoor, false, false, "a door in a wall at the back"),
    layout("lean_wardrobe", "leaning", Kind::LeanWardrobe, true, false, "a wardrobe at the back"),
    layout(
        "sit_chair",
        "sitting",
        Kind::Chair,
        false,
        true,
        "a chair: seat at the buttocks, legs, a backrest tangent to the back or 3-15 cm behind it",
    ),
    layout(
        "sit_armchair",
        "sitting",
        Kind::Armchair,
        true,
        true,
        "an upholstered armchair with armrests beside the arms",
    ),
    layout("sit_stool", "sitting", Kind::Stool, false, false, "a stool, no backrest"),
    layout(
        "sit_sofa",
        "sitting",
        Kind::Sofa,
        false,
        true,
        "a sofa 1.5-2.2 m wide with a thick backrest and armrests",
    ),
    layout("sit_bed_edge", "sitting", Kind::BedEdge, false, false, "the edge of a bed"),
    layout("sit_toilet", "sitting", Kind::Toilet, false, false, "a toilet bowl and its tank"),
    layout("sit_bench", "sitting", Kind::Bench, false, false, "a bench 1.2-2 m long, no backrest"),
    layout("floor_sit_floor", "sitting_floor", Kind::Floor, false, false, "the floor"),
    layout("floor_sit_rug", "sitting_floor", Kind::Rug, true, false, "a rug on the floor"),
    layout("kneel_floor", "kneeling", Kind::Floor, false, false, "the floor"),
    layout("kneel_rug", "kneeling", Kind::Rug, true, false, "a rug on the floor"),
    layout("lie_bed", "lying", Kind::LieBed, false, false, "a bed: mattress, frame, headboard"),
    layout("lie_sofa", "lying", Kind::LieSofa, true, true, "a sofa with backrest and armrests"),
    layout("lie_floor", "lying", Kind::Floor, false, false, "the floor"),
    layout(
        "sit_real",
        "sitting",
        Kind::RealSeat,
        false,
        true,
        "a real chair, armchair, sofa, stool, bench or toilet from the furniture folder",
    ),
    layout(
        "sit_real_unseen",
        "sitting",
        Kind::RealSeat,
        true,
        true,
        "a real seat from the held-out pieces (by source)",
    ),
    layout("lie_real", "lying", Kind::RealBed, false, false, "a real bed, head on its pillows"),
    layout(
        "lie_real_unseen",
        "lying",
        Kind::RealBed,
        true,
        false,
        "a real bed from the held-out pieces (by source)",
    ),
];
