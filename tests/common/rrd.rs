//! Reading .rrd files back with rerun's own decoder (tests of the rerun log).

use rerun::external::re_log_encoding::rrd::DecoderApp;
use rerun::external::re_log_types::LogMsg;
use std::collections::BTreeMap;
use std::path::Path;

/// Rows and staticness per entity path of an .rrd, as rerun decodes it.
#[derive(Debug, Default)]
pub struct Contents {
    pub rows: BTreeMap<String, usize>,
    pub is_static: BTreeMap<String, bool>,
    /// Smallest and largest `sim_time` of temporal rows [ns].
    pub sim_time_ns: Option<(i64, i64)>,
}

/// Decode `path` chunk by chunk.
pub fn read_rrd(path: &Path) -> Contents {
    let file = std::fs::File::open(path).expect("rrd exists");
    let mut c = Contents::default();
    for msg in DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let msg = msg.expect("rrd decodes");
        let LogMsg::ArrowMsg(_, arrow) = msg else {
            continue;
        };
        let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).expect("chunk decodes");
        let path = chunk.entity_path().to_string();
        *c.rows.entry(path.clone()).or_default() += chunk.num_rows();
        c.is_static.insert(path, chunk.is_static());
        if let Some(col) = chunk.timelines().get(&"sim_time".into()) {
            let r = col.time_range();
            let (lo, hi) = (r.min().as_i64(), r.max().as_i64());
            c.sim_time_ns = Some(match c.sim_time_ns {
                None => (lo, hi),
                Some((a, b)) => (a.min(lo), b.max(hi)),
            });
        }
    }
    c
}
