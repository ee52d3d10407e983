//! The drivers' micro-melt module (`examples/common/micro_melt.rs`): the two micro models'
//! parameters are the design's (docs/design.md §3 standard fluid, §9 the paper's Table 1),
//! the 2D box of a preset holds the bead count of its 3D box, a 2D box below 2 R_ee of its
//! chains is refused, and a `table1.csv` row of another dimension or N is refused.

#[path = "../examples/common/micro_melt.rs"]
mod micro_melt;

use micro_melt::{Melt, MicroModel};
use std::path::PathBuf;

fn table(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lhmm-micro-melt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn the_two_models_are_the_designs_melts() {
    let p2 = MicroModel::parse("paper-2d").unwrap();
    // docs/design.md §9 (the paper's Table 1).
    let d = p2.params();
    assert_eq!(
        (d.density, d.a, d.gamma, d.kbt, d.dt),
        (4.0, 25.0, 4.5, 1.0, 0.005)
    );
    assert_eq!((p2.fene().k, p2.fene().r0), (50.0, 1.5));
    assert_eq!(p2.dimension(), 2);
    // docs/design.md §3 (the standard fluid).
    let p3 = MicroModel::parse("standard-3d").unwrap();
    let d = p3.params();
    assert_eq!((d.density, d.a, d.gamma, d.dt), (3.0, 25.0, 4.5, 0.01));
    assert_eq!(p3.dimension(), 3);
    assert!(MicroModel::parse("paper").is_err());
    assert!(Melt::new(p3, 16).is_err());
    assert!(Melt::new(p2, 12).is_err());
    // N = 16 in 2D: the Green–Kubo set of docs/table1.md, Newtonian at η₀.
    let m16 = Melt::new(p2, 16).unwrap().measured().unwrap();
    assert_eq!((m16.eta0, m16.lambda), ((27.81, 3.52), 54.5));
    assert_eq!(m16.law().viscosity(0.1).unwrap(), 27.81);
    // A melt the drivers do not offer has no set: the table row is needed.
    let none = Melt {
        model: p3,
        chain: 16,
    };
    assert!(none.measured().unwrap_err().contains("--cy-params"));
    let m = Melt::new(p2, 8).unwrap().measured().unwrap();
    assert_eq!((m.eta0, m.lambda), ((11.58, 0.24), 4.4));
    // No resolved thinning: the law is Newtonian at η₀.
    let law = m.law();
    assert_eq!(law.viscosity(0.01).unwrap(), 11.58);
    assert_eq!(law.viscosity(10.0).unwrap(), 11.58);
}

#[test]
fn a_2d_box_holds_the_bead_count_of_the_3d_box() {
    let m2 = Melt::new(MicroModel::Paper2d, 8).unwrap();
    let m3 = micro_melt::STANDARD_3D_N8;
    for (e3, side) in [([8.0, 8.0, 3.0], 12.0), ([5.0, 5.0, 3.0], 7.5)] {
        let e2 = m2.edges_for(e3);
        assert_eq!(e2, [side, side, 1.0]);
        assert_eq!(m2.beads(e2).unwrap(), m3.beads(e3).unwrap());
    }
}

#[test]
fn a_2d_box_below_twice_the_end_to_end_distance_is_refused() {
    let m = Melt::new(MicroModel::Paper2d, 16).unwrap();
    let ree = m.check_box([10.0, 10.0, 1.0], 500, 1).unwrap();
    println!("2D N = 16: R_ee = {ree:.3} in a 10² box");
    let e = m.check_box([4.0, 4.0, 1.0], 500, 1).unwrap_err();
    assert!(e.contains("below 2 R_ee"), "{e}");
    assert!(!e.contains('\n'));
}

#[test]
fn a_table_row_of_another_dimension_or_chain_length_is_refused() {
    let head =
        "N,eta0,eta0_err,eta_inf,eta_inf_err,lambda,lambda_err,a,a_err,n,n_err,dimension,model\n";
    let t = table(
        "t.csv",
        &format!("{head}8,3.6,0.3,0.1,0.1,5.9,1,1.4,1,0.9,0.1,3,standard-3d\n16,20.0,1,1.0,0.1,15.0,1,1.0,1,0.5,0.1,2,paper-2d\n"),
    );
    let m2 = Melt::new(MicroModel::Paper2d, 8).unwrap();
    let e = m2.read_cy_params(&t).unwrap_err();
    assert!(
        e.contains("3D model `standard-3d`") && e.contains("2D melt"),
        "{e}"
    );
    let m16 = Melt::new(MicroModel::Paper2d, 16).unwrap();
    let law = m16.read_cy_params(&t).unwrap();
    assert_eq!((law.eta0, law.lambda), (20.0, 15.0));
    let m3 = micro_melt::STANDARD_3D_N8;
    assert_eq!(m3.read_cy_params(&t).unwrap().eta0, 3.6);
    // A table without the `dimension` column is of the 3D model.
    let old = table(
        "old.csv",
        "N,eta0,eta_inf,lambda,a,n\n8,3.6,0.1,5.9,1.4,0.9\n",
    );
    assert!(m2
        .read_cy_params(&old)
        .unwrap_err()
        .contains("no column `dimension`"));
    assert_eq!(m3.read_cy_params(&old).unwrap().eta0, 3.6);
    let no_row = Melt::new(MicroModel::Standard3d, 8).unwrap();
    let t16 = table(
        "t16.csv",
        &format!("{head}16,20.0,1,1.0,0.1,15.0,1,1.0,1,0.5,0.1,3,standard-3d\n"),
    );
    assert!(no_row
        .read_cy_params(&t16)
        .unwrap_err()
        .contains("no row with N = 8"));
}
