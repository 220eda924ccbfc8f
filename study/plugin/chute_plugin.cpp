/* chute-study LAMMPS plugin: the paper's contact law in two lean styles.

   pair_style chute/granular
   pair_coeff * * k_n e_n k_t xgammat mu
       Linear spring-dashpot normal force with coefficient-of-restitution damping
       (gamma_n = 2 zeta_n sqrt(k_n m_eff), exact e_n for every pair of a polydisperse
       packing), linear tangential spring with history, tangential dashpot xgammat times
       the normal one, Coulomb limit |F_t| <= mu |F_n| with the spring reset to the capped
       force. The same law as `pair granular hooke k_n e_n tangential linear_history k_t
       xgammat mu damping coeff_restitution`, without the generic sub-model machinery.
       The tangential history is stored per atom (partner ID + spring vector, both atoms
       of a pair keep a copy) by the companion fix chute/pair/history, which migrates with
       the atoms and is written to and read from restart files. The neighbour list is a
       newton-off half list: every rank computes the contacts of its own atoms and never
       writes to ghosts, so no reverse communication of histories is needed.

   fix ID group chute/walls k_n e_n k_t xgammat mu zplane ZLO [yplane YLO YHI]
       [store N]
       A flat frictional base (z = ZLO, grains above it) and optionally two flat side
       walls (y = YLO and y = YHI) in one pass over the grains, with the same contact law
       as `fix wall/gran granular hooke ... damping coeff_restitution` (m_eff = m).
       Per-atom history (3 values per wall kind) migrates and is saved in restart files.
       Per-atom output array, 16 columns: [flag, Fx, Fy, Fz (wall on grain), cx, cy, cz,
       r] for the base, then the same for the side walls. It is written only on the last
       step of each run command and, with `store N`, every N steps: between samples the
       walls cost one pass over the grains and the force of the few that touch.

   Built by study/plugin/build.py with the venv's MPI compiler wrapper and loaded with
   `plugin load`. */

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix.h"
#include "force.h"
#include "lammps.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "pair.h"
#include "update.h"
#include "utils.h"

#include <cmath>
#include <cstring>
#include <string>

#ifndef CHUTE_LAMMPS_VERSION
#error "CHUTE_LAMMPS_VERSION must be defined (the LAMMPS version string, e.g. \"22 Jul 2025\")"
#endif

extern "C" {
typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);
typedef struct {
  const char *version;
  const char *style;
  const char *name;
  const char *info;
  const char *author;
  union {
    lammpsplugin_factory1 *v1;
    lammpsplugin_factory2 *v2;
  } creator;
  void *handle;
} lammpsplugin_t;
typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);
void lammpsplugin_init(void *, void *, void *);
}

using namespace LAMMPS_NS;

namespace {

constexpr double EPSILON = 1e-10;    // history frame-update threshold (as LAMMPS granular)
constexpr int MAXCONTACT = 16;       // grain/grain contacts one grain may hold at once

inline double dot3(const double *a, const double *b)
{
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline double len3(const double *a)
{
  return sqrt(dot3(a, a));
}

/* Paper's contact law, one contact. dx = x_i - x_j (or grain minus wall point), r = |dx|,
   radsum = r_i + r_j (r_i for a wall), vr = v_i - v_j, wr = r_i w_i + r_j w_j, hist the
   tangential spring of i (updated in place when update != 0). Writes the force on i to
   force[3] and the vector -(n x F_t) to tq[3] (torque per unit lever arm); returns the
   total normal force (spring + dashpot). */
struct Law {
  double kn, kt, dampn, xt, mu;    // dampn = 2 zeta_n = -2 ln e_n / sqrt(pi^2 + ln^2 e_n)

  void set(double kn_, double en, double kt_, double xt_, double mu_)
  {
    kn = kn_;
    kt = kt_;
    xt = xt_;
    mu = mu_;
    const double logcor = log(en);
    dampn = -2.0 * logcor / sqrt(M_PI * M_PI + logcor * logcor);
  }

  inline double contact(const double *dx, double r, double radsum, const double *vr,
                      const double *wr, double meff, double dt, int update, double *hist,
                      double *force, double *tq) const
  {
    const double rinv = 1.0 / r;
    const double nx[3] = {dx[0] * rinv, dx[1] * rinv, dx[2] * rinv};
    const double delta = radsum - r;
    const double vnnr = dot3(vr, nx);
    const double vt[3] = {vr[0] - vnnr * nx[0], vr[1] - vnnr * nx[1], vr[2] - vnnr * nx[2]};
    // relative tangential velocity at the contact: vt - wr x n
    const double vtr[3] = {vt[0] - (wr[1] * nx[2] - wr[2] * nx[1]),
                           vt[1] - (wr[2] * nx[0] - wr[0] * nx[2]),
                           vt[2] - (wr[0] * nx[1] - wr[1] * nx[0])};

    const double fne = kn * delta;
    const double damp = dampn * sqrt(meff * kn);    // 2 zeta_n sqrt(k_n m_eff)
    const double fntot = fne - damp * vnnr;
    const double fscrit = mu * fabs(fntot);
    const double dampt = xt * damp;

    if (update) {
      // keep the spring in the tangent plane, preserving its length
      const double rsht = dot3(hist, nx);
      if (fabs(rsht) * kt > EPSILON * fscrit) {
        const double shr2 = dot3(hist, hist);
        hist[0] -= rsht * nx[0];
        hist[1] -= rsht * nx[1];
        hist[2] -= rsht * nx[2];
        const double prj2 = dot3(hist, hist);
        const double s = prj2 > 0.0 ? sqrt(shr2 / prj2) : 0.0;    // keep the length
        hist[0] *= s;
        hist[1] *= s;
        hist[2] *= s;
      }
      hist[0] += dt * vtr[0];
      hist[1] += dt * vtr[1];
      hist[2] += dt * vtr[2];
    }
    const double fdamp[3] = {-dampt * vtr[0], -dampt * vtr[1], -dampt * vtr[2]};
    double fs[3] = {-kt * hist[0] + fdamp[0], -kt * hist[1] + fdamp[1],
                    -kt * hist[2] + fdamp[2]};
    const double magfs2 = dot3(fs, fs);
    if (magfs2 > fscrit * fscrit) {
      const double magfs = sqrt(magfs2);
      if (dot3(hist, hist) != 0.0) {
        const double s = fscrit / magfs;
        fs[0] *= s;
        fs[1] *= s;
        fs[2] *= s;
        // the spring is reset to the elastic part of the capped force
        hist[0] = -(fs[0] - fdamp[0]) / kt;
        hist[1] = -(fs[1] - fdamp[1]) / kt;
        hist[2] = -(fs[2] - fdamp[2]) / kt;
      } else {
        fs[0] = fs[1] = fs[2] = 0.0;
      }
    }
    force[0] = fntot * nx[0] + fs[0];
    force[1] = fntot * nx[1] + fs[1];
    force[2] = fntot * nx[2] + fs[2];
    tq[0] = -(nx[1] * fs[2] - nx[2] * fs[1]);
    tq[1] = -(nx[2] * fs[0] - nx[0] * fs[2]);
    tq[2] = -(nx[0] * fs[1] - nx[1] * fs[0]);
    return fntot;
  }
};

Law parse_law(LAMMPS *lmp, char **arg)
{
  Law law{};
  double kn = utils::numeric(FLERR, arg[0], false, lmp);
  double en = utils::numeric(FLERR, arg[1], false, lmp);
  double kt = utils::numeric(FLERR, arg[2], false, lmp);
  double xt = utils::numeric(FLERR, arg[3], false, lmp);
  double mu = utils::numeric(FLERR, arg[4], false, lmp);
  if (kn <= 0.0 || kt < 0.0 || xt < 0.0 || mu < 0.0 || en <= 0.0 || en > 1.0)
    lmp->error->all(FLERR, "chute contact law needs k_n > 0, 0 < e_n <= 1, k_t >= 0, "
                           "xgammat >= 0, mu >= 0");
  law.set(kn, en, kt, xt, mu);
  return law;
}

/* ---------------------------------------------------------------------- */

class FixChutePairHistory : public Fix {
 public:
  int *npart = nullptr;            // contacts held by each atom
  tagint **ptag = nullptr;         // partner IDs
  double **shear = nullptr;        // 3 per partner: the tangential spring of this atom
  unsigned *seen = nullptr;        // bit k: slot k touched during the current force pass
  double maxdelta = 0.0;           // largest overlap of this rank's pairs in the last pass

  FixChutePairHistory(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    // scalar: largest grain/grain overlap among THIS RANK's pairs at the last force pass [D]
    // (not reduced over ranks, so reading it is not collective: chute's samplers reduce it)
    scalar_flag = 1;
    global_freq = 1;
    extscalar = 0;
    restart_peratom = 1;
    create_attribute = 1;
    maxexchange = 1 + 4 * MAXCONTACT;
    FixChutePairHistory::grow_arrays(atom->nmax);
    atom->add_callback(Atom::GROW);
    atom->add_callback(Atom::RESTART);
    for (int i = 0; i < atom->nmax; i++) npart[i] = 0;
  }

  ~FixChutePairHistory() override
  {
    atom->delete_callback(id, Atom::GROW);
    atom->delete_callback(id, Atom::RESTART);
    memory->destroy(npart);
    memory->destroy(ptag);
    memory->destroy(shear);
    memory->destroy(seen);
  }

  int setmask() override { return 0; }

  double compute_scalar() override { return maxdelta; }

  double *find_or_add(int i, tagint partner)
  {
    const int n = npart[i];
    tagint *t = ptag[i];
    for (int k = 0; k < n; k++)
      if (t[k] == partner) {
        seen[i] |= 1u << k;
        return &shear[i][3 * k];
      }
    if (n == MAXCONTACT)
      error->one(FLERR, "chute/granular: atom {} touches more than {} grains at once "
                        "(overlapping start or exploding run; check dt and the initial state)",
                 atom->tag[i], MAXCONTACT);
    t[n] = partner;
    double *h = &shear[i][3 * n];
    h[0] = h[1] = h[2] = 0.0;
    seen[i] |= 1u << n;
    npart[i] = n + 1;
    return h;
  }

  // drop the contacts not touched in this force pass (they have separated)
  void prune(int nlocal)
  {
    for (int i = 0; i < nlocal; i++) {
      const unsigned s = seen[i];
      const int n = npart[i];
      if (s != (1u << n) - 1u) {
        int m = 0;
        for (int k = 0; k < n; k++) {
          if (!(s & (1u << k))) continue;
          if (m != k) {
            ptag[i][m] = ptag[i][k];
            shear[i][3 * m] = shear[i][3 * k];
            shear[i][3 * m + 1] = shear[i][3 * k + 1];
            shear[i][3 * m + 2] = shear[i][3 * k + 2];
          }
          m++;
        }
        npart[i] = m;
      }
      seen[i] = 0;
    }
  }

  void grow_arrays(int nmax) override
  {
    memory->grow(npart, nmax, "chute/pair/history:npart");
    memory->grow(ptag, nmax, MAXCONTACT, "chute/pair/history:ptag");
    memory->grow(shear, nmax, 3 * MAXCONTACT, "chute/pair/history:shear");
    memory->grow(seen, nmax, "chute/pair/history:seen");
  }

  void copy_arrays(int i, int j, int /*delflag*/) override
  {
    npart[j] = npart[i];
    seen[j] = seen[i];
    for (int k = 0; k < npart[i]; k++) ptag[j][k] = ptag[i][k];
    for (int k = 0; k < 3 * npart[i]; k++) shear[j][k] = shear[i][k];
  }

  void set_arrays(int i) override
  {
    npart[i] = 0;
    seen[i] = 0;
  }

  int pack_exchange(int i, double *buf) override
  {
    int m = 0;
    buf[m++] = npart[i];
    for (int k = 0; k < npart[i]; k++) buf[m++] = (double) ptag[i][k];
    for (int k = 0; k < 3 * npart[i]; k++) buf[m++] = shear[i][k];
    return m;
  }

  int unpack_exchange(int nlocal, double *buf) override
  {
    int m = 0;
    const int n = (int) buf[m++];
    npart[nlocal] = n;
    seen[nlocal] = 0;
    for (int k = 0; k < n; k++) ptag[nlocal][k] = (tagint) buf[m++];
    for (int k = 0; k < 3 * n; k++) shear[nlocal][k] = buf[m++];
    return m;
  }

  int pack_restart(int i, double *buf) override
  {
    int m = 1;
    buf[m++] = npart[i];
    for (int k = 0; k < npart[i]; k++) buf[m++] = (double) ptag[i][k];
    for (int k = 0; k < 3 * npart[i]; k++) buf[m++] = shear[i][k];
    buf[0] = m;
    return m;
  }

  void unpack_restart(int nlocal, int nth) override
  {
    double **extra = atom->extra;
    int m = 0;
    for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
    m++;
    const int n = static_cast<int>(extra[nlocal][m++]);
    npart[nlocal] = n;
    seen[nlocal] = 0;
    for (int k = 0; k < n; k++) ptag[nlocal][k] = (tagint) extra[nlocal][m++];
    for (int k = 0; k < 3 * n; k++) shear[nlocal][k] = extra[nlocal][m++];
  }

  int size_restart(int i) override { return 2 + 4 * npart[i]; }
  int maxsize_restart() override { return 2 + 4 * MAXCONTACT; }

  double memory_usage() override
  {
    return (double) atom->nmax * (sizeof(int) + sizeof(unsigned) +
                                  MAXCONTACT * (sizeof(tagint) + 3 * sizeof(double)));
  }
};

/* ---------------------------------------------------------------------- */

class PairChuteGranular : public Pair {
 public:
  explicit PairChuteGranular(LAMMPS *lmp) : Pair(lmp)
  {
    single_enable = 1;
    no_virial_fdotr_compute = 1;
    finitecutflag = 1;
    single_extra = 12;
    svector = new double[single_extra];
  }

  ~PairChuteGranular() override
  {
    delete[] svector;
    if (allocated) {
      memory->destroy(setflag);
      memory->destroy(cutsq);
    }
  }

  void settings(int narg, char ** /*arg*/) override
  {
    if (narg != 0) error->all(FLERR, "pair_style chute/granular takes no arguments");
  }

  void coeff(int narg, char **arg) override
  {
    if (narg != 7)
      error->all(FLERR, "pair_coeff * * k_n e_n k_t xgammat mu (5 numbers) for chute/granular");
    if (!allocated) allocate();
    int ilo, ihi, jlo, jhi;
    utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
    utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
    law = parse_law(lmp, &arg[2]);
    have_law = 1;
    int count = 0;
    for (int i = ilo; i <= ihi; i++)
      for (int j = (jlo > i ? jlo : i); j <= jhi; j++) {
        setflag[i][j] = 1;
        count++;
      }
    if (count == 0) error->all(FLERR, "Incorrect args for pair coefficients");
  }

  void init_style() override
  {
    if (!atom->radius_flag || !atom->rmass_flag)
      error->all(FLERR, "pair chute/granular requires atom_style sphere (radius, rmass)");
    if (comm->ghost_velocity == 0)
      error->all(FLERR, "pair chute/granular requires comm_modify vel yes");
    neighbor->add_request(this, NeighConst::REQ_SIZE | NeighConst::REQ_NEWTON_OFF);
    dt = update->dt;

    Fix *f = modify->get_fix_by_id("CHUTE_PAIR_HISTORY");
    if (!f) f = modify->add_fix("CHUTE_PAIR_HISTORY all chute/pair/history");
    history = dynamic_cast<FixChutePairHistory *>(f);
    if (!history) error->all(FLERR, "fix CHUTE_PAIR_HISTORY is not a chute/pair/history fix");

    freeze_group_bit = 0;
    auto freezes = modify->get_fix_by_style("^freeze");
    if (!freezes.empty()) freeze_group_bit = freezes.front()->groupbit;

    // cutoff = sum of the largest radii of the types (grains of either kind)
    const int nt = atom->ntypes;
    std::vector<double> onerad(nt + 1, 0.0), maxrad(nt + 1, 0.0);
    for (int i = 0; i < atom->nlocal; i++) {
      const int t = atom->type[i];
      if (atom->radius[i] > onerad[t]) onerad[t] = atom->radius[i];
    }
    MPI_Allreduce(&onerad[1], &maxrad[1], nt, MPI_DOUBLE, MPI_MAX, world);
    maxrad_ = maxrad;
  }

  double init_one(int i, int j) override
  {
    if (!have_law) error->all(FLERR, "pair chute/granular: pair_coeff not set");
    return maxrad_[i] + maxrad_[j];
  }

  void compute(int eflag, int vflag) override
  {
    ev_init(eflag, vflag);
    const int update_hist = update->setupflag ? 0 : 1;

    double **x = atom->x;
    double **v = atom->v;
    double **f = atom->f;
    double **omega = atom->omega;
    double **torque = atom->torque;
    double *radius = atom->radius;
    double *rmass = atom->rmass;
    int *mask = atom->mask;
    tagint *tag = atom->tag;
    const int nlocal = atom->nlocal;

    double maxdelta = 0.0;
    const int inum = list->inum;
    int *ilist = list->ilist;
    int *numneigh = list->numneigh;
    int **firstneigh = list->firstneigh;

    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      const double xi = x[i][0], yi = x[i][1], zi = x[i][2];
      const double radi = radius[i];
      int *jlist = firstneigh[i];
      const int jnum = numneigh[i];
      for (int jj = 0; jj < jnum; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        const double dx[3] = {xi - x[j][0], yi - x[j][1], zi - x[j][2]};
        const double rsq = dot3(dx, dx);
        const double radj = radius[j];
        const double radsum = radi + radj;
        if (rsq >= radsum * radsum) continue;

        const double r = sqrt(rsq);
        const double vr[3] = {v[i][0] - v[j][0], v[i][1] - v[j][1], v[i][2] - v[j][2]};
        const double wr[3] = {radi * omega[i][0] + radj * omega[j][0],
                              radi * omega[i][1] + radj * omega[j][1],
                              radi * omega[i][2] + radj * omega[j][2]};
        const double mi = rmass[i], mj = rmass[j];
        double meff = mi * mj / (mi + mj);
        if (mask[i] & freeze_group_bit) meff = mj;
        if (mask[j] & freeze_group_bit) meff = mi;

        double *hi = history->find_or_add(i, tag[j]);
        double force[3], tq[3];
        law.contact(dx, r, radsum, vr, wr, meff, dt, update_hist, hi, force, tq);
        const double half_delta = 0.5 * (radsum - r);
        if (radsum - r > maxdelta) maxdelta = radsum - r;

        f[i][0] += force[0];
        f[i][1] += force[1];
        f[i][2] += force[2];
        const double li = radi - half_delta;
        torque[i][0] += li * tq[0];
        torque[i][1] += li * tq[1];
        torque[i][2] += li * tq[2];

        if (j < nlocal) {
          f[j][0] -= force[0];
          f[j][1] -= force[1];
          f[j][2] -= force[2];
          const double lj = radj - half_delta;
          torque[j][0] += lj * tq[0];
          torque[j][1] += lj * tq[1];
          torque[j][2] += lj * tq[2];
          double *hj = history->find_or_add(j, tag[i]);
          hj[0] = -hi[0];
          hj[1] = -hi[1];
          hj[2] = -hi[2];
        }
        if (evflag)
          ev_tally_xyz(i, j, nlocal, 0, 0.0, 0.0, force[0], force[1], force[2], dx[0], dx[1],
                       dx[2]);
      }
    }
    history->prune(nlocal);
    history->maxdelta = maxdelta;
  }

  // Force of the current contact without updating its history (compute pair/local).
  // fforce = total normal force (spring + dashpot) / r; svector = [Fs_x, Fs_y, Fs_z, |Fs|,
  // 0, 0, 0, 0, 0, dx, dy, dz] as `pair granular`.
  double single(int i, int j, int /*itype*/, int /*jtype*/, double rsq, double /*fc*/,
                double /*flj*/, double &fforce) override
  {
    for (int k = 0; k < single_extra; k++) svector[k] = 0.0;
    fforce = 0.0;
    double *radius = atom->radius;
    const double radsum = radius[i] + radius[j];
    if (rsq >= radsum * radsum) return 0.0;
    double **x = atom->x, **v = atom->v, **omega = atom->omega;
    const double dx[3] = {x[i][0] - x[j][0], x[i][1] - x[j][1], x[i][2] - x[j][2]};
    const double r = sqrt(rsq);
    const double vr[3] = {v[i][0] - v[j][0], v[i][1] - v[j][1], v[i][2] - v[j][2]};
    const double wr[3] = {radius[i] * omega[i][0] + radius[j] * omega[j][0],
                          radius[i] * omega[i][1] + radius[j] * omega[j][1],
                          radius[i] * omega[i][2] + radius[j] * omega[j][2]};
    const double mi = atom->rmass[i], mj = atom->rmass[j];
    double meff = mi * mj / (mi + mj);
    if (atom->mask[i] & freeze_group_bit) meff = mj;
    if (atom->mask[j] & freeze_group_bit) meff = mi;
    double h[3] = {0.0, 0.0, 0.0};
    if (i < atom->nlocal) {
      const tagint tj = atom->tag[j];
      for (int k = 0; k < history->npart[i]; k++)
        if (history->ptag[i][k] == tj) {
          h[0] = history->shear[i][3 * k];
          h[1] = history->shear[i][3 * k + 1];
          h[2] = history->shear[i][3 * k + 2];
        }
    }
    double force[3], tq[3];
    const double fn = law.contact(dx, r, radsum, vr, wr, meff, dt, 0, h, force, tq);
    fforce = fn / r;
    svector[0] = force[0] - fn * dx[0] / r;
    svector[1] = force[1] - fn * dx[1] / r;
    svector[2] = force[2] - fn * dx[2] / r;
    svector[3] = len3(svector);
    svector[9] = dx[0];
    svector[10] = dx[1];
    svector[11] = dx[2];
    return 0.0;
  }

  void write_restart(FILE *fp) override
  {
    const double c[5] = {law.kn, law.dampn, law.kt, law.xt, law.mu};
    fwrite(c, sizeof(double), 5, fp);
  }

  void read_restart(FILE *fp) override
  {
    double c[5];
    if (comm->me == 0) utils::sfread(FLERR, c, sizeof(double), 5, fp, nullptr, error);
    MPI_Bcast(c, 5, MPI_DOUBLE, 0, world);
    allocate();
    law.kn = c[0];
    law.dampn = c[1];
    law.kt = c[2];
    law.xt = c[3];
    law.mu = c[4];
    have_law = 1;
    for (int i = 1; i <= atom->ntypes; i++)
      for (int j = i; j <= atom->ntypes; j++) setflag[i][j] = 1;
  }

  void reset_dt() override { dt = update->dt; }

 private:
  Law law{};
  int have_law = 0;
  double dt = 0.0;
  int freeze_group_bit = 0;
  FixChutePairHistory *history = nullptr;
  std::vector<double> maxrad_;

  void allocate()
  {
    if (allocated) return;
    allocated = 1;
    const int n = atom->ntypes;
    memory->create(setflag, n + 1, n + 1, "pair:setflag");
    for (int i = 1; i <= n; i++)
      for (int j = i; j <= n; j++) setflag[i][j] = 0;
    memory->create(cutsq, n + 1, n + 1, "pair:cutsq");
  }
};

/* ---------------------------------------------------------------------- */

class FixChuteWalls : public Fix {
 public:
  FixChuteWalls(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    const char *usage = "fix ID group chute/walls k_n e_n k_t xgammat mu zplane ZLO "
                        "[yplane YLO YHI] [store N]";
    if (narg < 10) error->all(FLERR, "Illegal fix chute/walls: {}", usage);
    if (!atom->radius_flag || !atom->omega_flag) error->all(FLERR, "fix chute/walls requires atom_style sphere");
    law = parse_law(lmp, &arg[3]);
    int iarg = 8;
    bool have_z = false;
    while (iarg < narg) {
      if (strcmp(arg[iarg], "zplane") == 0 && iarg + 1 < narg) {
        zlo = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        have_z = true;
        iarg += 2;
      } else if (strcmp(arg[iarg], "yplane") == 0 && iarg + 2 < narg) {
        ylo = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        yhi = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
        if (yhi <= ylo) error->all(FLERR, "fix chute/walls: yplane needs YLO < YHI");
        side = 1;
        iarg += 3;
      } else if (strcmp(arg[iarg], "store") == 0 && iarg + 1 < narg) {
        store_every = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
        if (store_every < 0) error->all(FLERR, "fix chute/walls: store N needs N >= 0");
        iarg += 2;
      } else {
        error->all(FLERR, "Illegal fix chute/walls keyword {}: {}", arg[iarg], usage);
      }
    }
    if (!have_z) error->all(FLERR, "fix chute/walls needs zplane ZLO: {}", usage);

    restart_peratom = 1;
    create_attribute = 1;
    peratom_flag = 1;
    size_peratom_cols = 16;
    peratom_freq = 1;
    maxexchange = 6;
    FixChuteWalls::grow_arrays(atom->nmax);
    atom->add_callback(Atom::GROW);
    atom->add_callback(Atom::RESTART);
    for (int i = 0; i < atom->nmax; i++) {
      for (int k = 0; k < 6; k++) hist[i][k] = 0.0;
      for (int k = 0; k < 16; k++) array_atom[i][k] = 0.0;
    }
  }

  ~FixChuteWalls() override
  {
    atom->delete_callback(id, Atom::GROW);
    atom->delete_callback(id, Atom::RESTART);
    memory->destroy(hist);
    memory->destroy(array_atom);
  }

  int setmask() override { return FixConst::POST_FORCE; }

  void init() override { dt = update->dt; }

  void setup(int vflag) override { post_force(vflag); }

  void post_force(int /*vflag*/) override
  {
    const int update_hist = update->setupflag ? 0 : 1;
    const bigint step = update->ntimestep;
    const int store = (step == update->endstep) || update->setupflag ||
        (store_every > 0 && step % store_every == 0);

    double **x = atom->x, **v = atom->v, **f = atom->f;
    double **omega = atom->omega, **torque = atom->torque;
    double *radius = atom->radius, *rmass = atom->rmass;
    int *mask = atom->mask;
    const int nlocal = atom->nlocal;
    double **out = array_atom;

    for (int i = 0; i < nlocal; i++) {
      if (store)
        for (int k = 0; k < 16; k++) out[i][k] = 0.0;
      if (!(mask[i] & groupbit)) continue;
      const double rad = radius[i];
      // base: grain centre above zlo
      const double dz = x[i][2] - zlo;
      if (dz < rad) {
        const double dx[3] = {0.0, 0.0, dz};
        wall_contact(i, dx, fabs(dz), rad, x, v, omega, f, torque, rmass, update_hist, &hist[i][0],
                     store ? &out[i][0] : nullptr);
      } else if (hist[i][0] != 0.0 || hist[i][1] != 0.0 || hist[i][2] != 0.0) {
        hist[i][0] = hist[i][1] = hist[i][2] = 0.0;
      }
      if (side) {
        const double d1 = x[i][1] - ylo, d2 = yhi - x[i][1];
        const double dy = d1 < d2 ? d1 : -d2;
        if (fabs(dy) < rad) {
          const double dx[3] = {0.0, dy, 0.0};
          wall_contact(i, dx, fabs(dy), rad, x, v, omega, f, torque, rmass, update_hist,
                       &hist[i][3], store ? &out[i][8] : nullptr);
        } else if (hist[i][3] != 0.0 || hist[i][4] != 0.0 || hist[i][5] != 0.0) {
          hist[i][3] = hist[i][4] = hist[i][5] = 0.0;
        }
      }
    }
  }

  void grow_arrays(int nmax) override
  {
    memory->grow(hist, nmax, 6, "chute/walls:hist");
    memory->grow(array_atom, nmax, 16, "chute/walls:array_atom");
  }

  void copy_arrays(int i, int j, int /*delflag*/) override
  {
    for (int k = 0; k < 6; k++) hist[j][k] = hist[i][k];
    for (int k = 0; k < 16; k++) array_atom[j][k] = array_atom[i][k];
  }

  void set_arrays(int i) override
  {
    for (int k = 0; k < 6; k++) hist[i][k] = 0.0;
    for (int k = 0; k < 16; k++) array_atom[i][k] = 0.0;
  }

  int pack_exchange(int i, double *buf) override
  {
    for (int k = 0; k < 6; k++) buf[k] = hist[i][k];
    return 6;
  }

  int unpack_exchange(int nlocal, double *buf) override
  {
    for (int k = 0; k < 6; k++) hist[nlocal][k] = buf[k];
    for (int k = 0; k < 16; k++) array_atom[nlocal][k] = 0.0;
    return 6;
  }

  int pack_restart(int i, double *buf) override
  {
    buf[0] = 7;
    for (int k = 0; k < 6; k++) buf[k + 1] = hist[i][k];
    return 7;
  }

  void unpack_restart(int nlocal, int nth) override
  {
    double **extra = atom->extra;
    int m = 0;
    for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
    m++;
    for (int k = 0; k < 6; k++) hist[nlocal][k] = extra[nlocal][m++];
  }

  int size_restart(int) override { return 7; }
  int maxsize_restart() override { return 7; }

  void reset_dt() override { dt = update->dt; }

  double memory_usage() override { return (double) atom->nmax * 22 * sizeof(double); }

 private:
  Law law{};
  double zlo = 0.0, ylo = 0.0, yhi = 0.0, dt = 0.0;
  int side = 0, store_every = 0;
  double **hist = nullptr;

  inline void wall_contact(int i, const double *dx, double r, double rad, double **x,
                           double **v, double **omega, double **f, double **torque,
                           double *rmass, int update_hist, double *h, double *out) const
  {
    const double wr[3] = {rad * omega[i][0], rad * omega[i][1], rad * omega[i][2]};
    double force[3], tq[3];
    law.contact(dx, r, rad, v[i], wr, rmass[i], dt, update_hist, h, force, tq);
    f[i][0] += force[0];
    f[i][1] += force[1];
    f[i][2] += force[2];
    torque[i][0] += rad * tq[0];
    torque[i][1] += rad * tq[1];
    torque[i][2] += rad * tq[2];
    if (out) {
      out[0] = 1.0;
      out[1] = force[0];
      out[2] = force[1];
      out[3] = force[2];
      out[4] = x[i][0] - dx[0];
      out[5] = x[i][1] - dx[1];
      out[6] = x[i][2] - dx[2];
      out[7] = rad;
    }
  }
};

Pair *pair_creator(LAMMPS *lmp)
{
  return new PairChuteGranular(lmp);
}
Fix *history_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixChutePairHistory(lmp, argc, argv);
}
Fix *walls_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixChuteWalls(lmp, argc, argv);
}

}    // namespace

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  lammpsplugin_t plugin;
  auto register_plugin = (lammpsplugin_regfunc) regfunc;

  plugin.version = CHUTE_LAMMPS_VERSION;
  plugin.author = "chute-study";
  plugin.handle = handle;

  plugin.style = "pair";
  plugin.name = "chute/granular";
  plugin.info = "chute-study granular pair style (hooke, coeff_restitution, linear_history)";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &pair_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "chute/pair/history";
  plugin.info = "chute-study per-atom contact history for pair chute/granular";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &history_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "chute/walls";
  plugin.info = "chute-study flat frictional base and side walls in one pass";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &walls_creator;
  (*register_plugin)(&plugin, lmp);
}
