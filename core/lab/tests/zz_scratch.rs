mod common;
use coflyers_lab::*;
#[test]
fn big() {
    let t = common::circles(4096, 402);
    let scene = common::scene();
    let dir = std::path::Path::new("/tmp/labbig");
    let st = std::time::Instant::now(); plot::top_view(&dir.join("t2.png"), "big", &t, &scene, plot::PlotSize::SQUARE).unwrap(); eprintln!("top {:?}", st.elapsed());
    let st = std::time::Instant::now(); plot::altitude(&dir.join("t3.png"), "big", &t, plot::PlotSize::WIDE).unwrap(); eprintln!("alt {:?}", st.elapsed());
}
