//! The result tables of a streamed run, written row by row as its parts arrive: the same
//! bytes as the tables of the whole run ([`crate::output::tables`]) and their decimation
//! (`[output] every`), in memory independent of the number of steps.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::model::mechanism::Mechanism;
use crate::output::tables::{energy_table, states_table, torques_table, write_row};
use crate::scheme::simulate::Trajectory;

type Writer = csv::Writer<BufWriter<File>>;

/// One table written row by row: its file, its writer, whether the header is out.
struct StreamedTable {
    path: PathBuf,
    writer: Writer,
    started: bool,
}

impl StreamedTable {
    fn create(path: PathBuf) -> std::io::Result<Self> {
        let writer = csv::Writer::from_writer(BufWriter::new(File::create(&path)?));
        Ok(Self {
            path,
            writer,
            started: false,
        })
    }

    fn write(&mut self, header: &[String], row: &[f64]) -> Result<(), csv::Error> {
        self.start(header)?;
        write_row(&mut self.writer, row)
    }

    /// Writes the header unless it is out.
    fn start(&mut self, header: &[String]) -> Result<(), csv::Error> {
        if !self.started {
            self.writer.write_record(header)?;
            self.started = true;
        }
        Ok(())
    }

    /// Flushes the rows and puts them on the disk.
    fn finish(self) -> std::io::Result<()> {
        let file = self
            .writer
            .into_inner()
            .map_err(|e| e.into_error())?
            .into_inner()
            .map_err(|e| e.into_error())?;
        file.sync_all()
    }
}

/// A row held back by the decimation: written at the end if no later row comes.
type Pending = (Vec<f64>, Vec<f64>);

/// `states.csv`, `energy.csv` and (with actuators) `torques.csv` of a run, written as its
/// states arrive. With `every` = K > 1, states and energies are written at the states
/// n = 0, K, 2K, … and the last, the energy's residual column then holding the largest |R_n|
/// of the steps since the previous written row (as [`crate::study::decimate_energy`]);
/// `torques.csv` has every step.
pub struct StreamedTables<'a> {
    mech: &'a Mechanism,
    every: usize,
    with_internal: bool,
    states: StreamedTable,
    energy: StreamedTable,
    torques: Option<StreamedTable>,
    headers: Option<[Vec<String>; 3]>,
    pending: Option<Pending>,
    residual_since: f64,
}

impl<'a> StreamedTables<'a> {
    /// Creates the files in `dir`; `with_internal` adds the internal-dynamics columns.
    pub fn create(
        dir: &Path,
        mech: &'a Mechanism,
        every: usize,
        with_internal: bool,
    ) -> std::io::Result<Self> {
        let torques = (!mech.system.actuators.is_empty())
            .then(|| StreamedTable::create(dir.join("torques.csv")))
            .transpose()?;
        Ok(Self {
            mech,
            every: every.max(1),
            with_internal,
            states: StreamedTable::create(dir.join("states.csv"))?,
            energy: StreamedTable::create(dir.join("energy.csv"))?,
            torques,
            headers: None,
            pending: None,
            residual_since: 0.0,
        })
    }

    /// The names of the files, in the order they are listed.
    pub fn names(&self) -> Vec<String> {
        let mut names = vec!["states.csv".to_string(), "energy.csv".to_string()];
        if self.torques.is_some() {
            names.push("torques.csv".into());
        }
        names
    }

    /// Writes the states of `part` from entry `new` on (`fresh`, their copy
    /// `part.part_from(new)`) and the steps ending at them, with the internal-dynamics series of
    /// those states when the tables have its columns.
    pub fn add(
        &mut self,
        (part, new): (&Trajectory, usize),
        fresh: &Trajectory,
        internal: Option<&[Option<(f64, f64)>]>,
    ) -> Result<(), String> {
        let servos = &self.mech.system.servos;
        let internal = internal.filter(|_| self.with_internal);
        let states = states_table(self.mech, servos, fresh, internal);
        let energy = energy_table(fresh);
        let torques = torques_table(self.mech, &part.part_from(new.saturating_sub(1)));
        let residual = energy
            .header
            .iter()
            .position(|h| h == "residual")
            .unwrap_or(0);
        let headers =
            self.headers
                .get_or_insert([states.header, energy.header, torques.header.clone()]);
        let fail = |path: &Path, e: csv::Error| format!("cannot write {}: {e}", path.display());
        for (i, (s, mut e)) in states.rows.into_iter().zip(energy.rows).enumerate() {
            let n = fresh.first + i;
            if self.every > 1 && n > 0 {
                self.residual_since = self.residual_since.max(e[residual].abs());
                e[residual] = self.residual_since;
            }
            if n.is_multiple_of(self.every) {
                self.states
                    .write(&headers[0], &s)
                    .map_err(|x| fail(&self.states.path, x))?;
                self.energy
                    .write(&headers[1], &e)
                    .map_err(|x| fail(&self.energy.path, x))?;
                self.residual_since = 0.0;
                self.pending = None;
            } else {
                self.pending = Some((s, e));
            }
        }
        if let Some(t) = &mut self.torques {
            for row in &torques.rows {
                t.write(&headers[2], row).map_err(|x| fail(&t.path, x))?;
            }
        }
        Ok(())
    }

    /// Writes the last state if the decimation held it back, and puts the files on the disk.
    pub fn finish(mut self) -> Result<(), String> {
        let fail = |path: &Path, e: String| format!("cannot write {}: {e}", path.display());
        if let (Some((s, e)), Some(h)) = (self.pending.take(), &self.headers) {
            self.states
                .write(&h[0], &s)
                .map_err(|x| fail(&self.states.path, x.to_string()))?;
            self.energy
                .write(&h[1], &e)
                .map_err(|x| fail(&self.energy.path, x.to_string()))?;
        }
        if let (Some(t), Some(h)) = (&mut self.torques, &self.headers) {
            // A run of no step has a torque table of its header only.
            t.start(&h[2]).map_err(|x| fail(&t.path, x.to_string()))?;
        }
        let mut tables = vec![self.states, self.energy];
        tables.extend(self.torques);
        for t in tables {
            let path = t.path.clone();
            t.finish().map_err(|e| fail(&path, e.to_string()))?;
        }
        Ok(())
    }
}
