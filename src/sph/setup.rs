//! Lattice set-ups of the validation and benchmark cases (no allocation): plane channel
//! between plates, fully periodic box, periodic square array of cylinders. Fluid
//! particles sit on the square lattice (i + ½, j + ½)·dx with mass ρ₀/d_lattice ≈ ρ₀ dx² (see [`lattice_number_density`]); wall and body
//! dummy particles sit on the same lattice, one kernel support (rounded up) thick.

use super::domain::Domain;
use super::kernel::Kernel;
use super::particles::Sph;
use super::walls::{disk_lattice, plate_lattice, Solid};
use crate::error::{positive, Error};
use glam::DVec2;

/// The number density Σⱼ W(|xⱼ|) of the infinite square lattice of spacing `dx` (self
/// included): the lattice particles' mass ρ₀ / this makes the summation density exactly
/// ρ₀ on the undisturbed lattice (rather than ρ₀ (1 + O(lattice error))).
pub fn lattice_number_density(kernel: &Kernel, dx: f64) -> f64 {
    let n = libm::ceil(kernel.support() / dx) as i64 + 1;
    let mut d = 0.0;
    for j in -n..=n {
        for i in -n..=n {
            d += kernel.w(dx * libm::sqrt((i * i + j * j) as f64));
        }
    }
    d
}

fn check_n(n: usize, name: &'static str) -> Result<(), Error> {
    if n == 0 {
        return Err(Error::InvalidParameter {
            name,
            reason: "must be > 0",
        });
    }
    Ok(())
}

/// Plates at y = 0 and y = `width`, periodic in x over `n_along` lattice spacings,
/// `n_across` fluid rows, `wall_layers` rows of dummy particles per plate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Channel {
    /// Plate separation L.
    pub width: f64,
    /// Fluid rows across the channel (dx = L / n_across).
    pub n_across: usize,
    /// Lattice columns along the periodic x direction.
    pub n_along: usize,
    /// Dummy rows per plate (≥ support/dx).
    pub wall_layers: usize,
}

impl Channel {
    /// Lattice spacing dx = L / n_across.
    pub fn dx(&self) -> f64 {
        self.width / self.n_across as f64
    }

    /// The box: x ∈ [0, n_along dx) periodic, y ∈ [−layers dx, L + layers dx).
    pub fn domain(&self) -> Result<Domain, Error> {
        positive(self.width, "width")?;
        check_n(self.n_across, "n_across")?;
        check_n(self.n_along, "n_along")?;
        let dx = self.dx();
        let pad = self.wall_layers as f64 * dx;
        Domain::new(
            DVec2::new(0.0, -pad),
            DVec2::new(self.n_along as f64 * dx, self.width + pad),
            true,
            false,
        )
    }

    /// Particles in all (fluid + walls).
    pub fn particles(&self) -> usize {
        self.n_along * (self.n_across + 2 * self.wall_layers)
    }

    /// Adds the plates as solids, their dummy particles (at rest) and the fluid (at rest).
    pub fn fill(&self, sph: &mut Sph<'_>, rho0: f64) -> Result<(), Error> {
        let dx = self.dx();
        let m = rho0 / lattice_number_density(&sph.params().kernel, dx);
        sph.add_solid(Solid::Below(0.0))?;
        sph.add_solid(Solid::Above(self.width))?;
        for below in [true, false] {
            let y = if below { 0.0 } else { self.width };
            for x in plate_lattice(0.0, dx, self.n_along, y, self.wall_layers, below) {
                sph.add_wall(x, DVec2::ZERO, m)?;
            }
        }
        for j in 0..self.n_across {
            for i in 0..self.n_along {
                let x = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * dx;
                sph.add_fluid(x, DVec2::ZERO, m)?;
            }
        }
        Ok(())
    }
}

/// A fully periodic box [0, nx dx) × [0, ny dx) of fluid at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodicBox {
    /// Lattice spacing.
    pub dx: f64,
    /// Columns.
    pub nx: usize,
    /// Rows.
    pub ny: usize,
}

impl PeriodicBox {
    /// The box, periodic in x and y.
    pub fn domain(&self) -> Result<Domain, Error> {
        positive(self.dx, "dx")?;
        check_n(self.nx, "nx")?;
        check_n(self.ny, "ny")?;
        Domain::new(
            DVec2::ZERO,
            DVec2::new(self.nx as f64, self.ny as f64) * self.dx,
            true,
            true,
        )
    }

    /// Particles in all.
    pub fn particles(&self) -> usize {
        self.nx * self.ny
    }

    /// Adds the fluid (at rest).
    pub fn fill(&self, sph: &mut Sph<'_>, rho0: f64) -> Result<(), Error> {
        let m = rho0 / lattice_number_density(&sph.params().kernel, self.dx);
        for j in 0..self.ny {
            for i in 0..self.nx {
                let x = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * self.dx;
                sph.add_fluid(x, DVec2::ZERO, m)?;
            }
        }
        Ok(())
    }
}

/// One cell of a periodic square array of cylinders: cell side `cell`, a cylinder of
/// `radius` at the centre, `n` lattice spacings per side; dummy particles fill the
/// cylinder to a depth of `depth` (≥ the kernel support).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CylinderArray {
    /// Cell side L.
    pub cell: f64,
    /// Cylinder radius R.
    pub radius: f64,
    /// Lattice spacings per side (dx = L / n).
    pub n: usize,
    /// Thickness of the dummy layer inside the cylinder.
    pub depth: f64,
}

impl CylinderArray {
    /// Lattice spacing.
    pub fn dx(&self) -> f64 {
        self.cell / self.n as f64
    }

    /// The cylinder centre.
    pub fn centre(&self) -> DVec2 {
        DVec2::splat(0.5 * self.cell)
    }

    /// Solid fraction c = πR²/L².
    pub fn solid_fraction(&self) -> f64 {
        core::f64::consts::PI * self.radius * self.radius / (self.cell * self.cell)
    }

    /// The periodic cell.
    pub fn domain(&self) -> Result<Domain, Error> {
        positive(self.cell, "cell")?;
        positive(self.radius, "radius")?;
        check_n(self.n, "n")?;
        if 2.0 * self.radius >= self.cell {
            return Err(Error::InvalidParameter {
                name: "radius",
                reason: "the cylinder must fit in the cell",
            });
        }
        Domain::new(DVec2::ZERO, DVec2::splat(self.cell), true, true)
    }

    /// Fluid lattice points (outside the cylinder) and dummy points, counted.
    pub fn counts(&self) -> (usize, usize) {
        let dx = self.dx();
        let c = self.centre();
        let r2 = self.radius * self.radius;
        let mut fluid = 0;
        for j in 0..self.n {
            for i in 0..self.n {
                let x = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * dx;
                if (x - c).length_squared() >= r2 {
                    fluid += 1;
                }
            }
        }
        let walls = disk_lattice(DVec2::ZERO, dx, c, self.radius, self.depth).count();
        (fluid, walls)
    }

    /// Adds the cylinder (solid and dummy particles at rest) and the fluid (at rest).
    pub fn fill(&self, sph: &mut Sph<'_>, rho0: f64) -> Result<(), Error> {
        let dx = self.dx();
        let m = rho0 / lattice_number_density(&sph.params().kernel, dx);
        let c = self.centre();
        sph.add_solid(Solid::Disk {
            centre: c,
            radius: self.radius,
        })?;
        for x in disk_lattice(DVec2::ZERO, dx, c, self.radius, self.depth) {
            sph.add_wall(x, DVec2::ZERO, m)?;
        }
        let r2 = self.radius * self.radius;
        for j in 0..self.n {
            for i in 0..self.n {
                let x = DVec2::new(i as f64 + 0.5, j as f64 + 0.5) * dx;
                if (x - c).length_squared() >= r2 {
                    sph.add_fluid(x, DVec2::ZERO, m)?;
                }
            }
        }
        Ok(())
    }
}
