/* chute-study LAMMPS plugin: the paper's contact law in two lean styles.

   pair_style chute/granular
   pair_coeff * * k_n e_n k_t xgammat mu
       Linear spring-dashpot normal force with coefficient-of-restitution damping
       (gamma_n = 2 zeta_n sqrt(k_n m_eff), exact e_n for every pair of a polydisperse
       packing), linear tangential spring with history, tangential dashpot xgammat times
       the normal one, Coulomb limit |F_t| <= mu |F_n| with the spring reset to the capped
       force. The same law as `pair granular hooke k_n e_n tangential linear_history k_t
       xgammat mu damping coeff_restitution`, without the generic sub-model machinery.
       The tangential springs are kept by the companion fix chute/pair/history as
       LAMMPS's fix neigh/history keeps them: during the force loop per neighbour-list
       slot (arrays parallel to the pair's list: spring, normal dashpot, contact flag),
       found in O(1); at every list rebuild (pre_exchange, and at the end of each run) they
       go to per-atom partner lists (partner ID + spring, both atoms of a pair keep a
       copy), which migrate with the atoms and are what restart files hold (the format of
       the per-atom storage of earlier versions: their restart files load), and come back
       into the new list's slots by partner ID (post_neighbor). The list is a newton-on
       half list when `newton` is on (LAMMPS's default): a pair with a ghost atom is
       listed on one rank only, forces on ghosts go back by LAMMPS's reverse communication
       and the ghost's copy of the spring by the fix's; with `newton off`, such pairs are
       on both ranks' lists and nothing is sent back.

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

/* Contact normals: the operations the law needs of n. GeneralNormal holds any unit
   vector (grain/grain); AxisNormal<A> one along axis A, n = s e_A with s = d / |d| as
   computed for a general normal (a flat wall), so that every operation gives bit for bit
   what GeneralNormal gives for (0, .., s, .., 0) (IEEE: x - 0 = x, 0 - y = -y, x + 0 = x up
   to the sign of a zero), without the products by zero. */
struct GeneralNormal {
  double n[3];
  double dot(const double *v) const { return v[0] * n[0] + v[1] * n[1] + v[2] * n[2]; }
  // out = v - c n
  void sub(const double *v, double c, double *out) const
  {
    out[0] = v[0] - c * n[0];
    out[1] = v[1] - c * n[1];
    out[2] = v[2] - c * n[2];
  }
  // v -= c n
  void sub_inplace(double c, double *v) const
  {
    v[0] -= c * n[0];
    v[1] -= c * n[1];
    v[2] -= c * n[2];
  }
  // out = w x n
  void cross_n(const double *w, double *out) const
  {
    out[0] = w[1] * n[2] - w[2] * n[1];
    out[1] = w[2] * n[0] - w[0] * n[2];
    out[2] = w[0] * n[1] - w[1] * n[0];
  }
  // out = c n + v
  void scale_add(double c, const double *v, double *out) const
  {
    out[0] = c * n[0] + v[0];
    out[1] = c * n[1] + v[1];
    out[2] = c * n[2] + v[2];
  }
  // out = -(n x v)
  void minus_n_cross(const double *v, double *out) const
  {
    out[0] = -(n[1] * v[2] - n[2] * v[1]);
    out[1] = -(n[2] * v[0] - n[0] * v[2]);
    out[2] = -(n[0] * v[1] - n[1] * v[0]);
  }
};

template <int A> struct AxisNormal {
  static_assert(A == 1 || A == 2, "flat walls normal to y or z");
  double s;
  double dot(const double *v) const { return v[A] * s; }
  void sub(const double *v, double c, double *out) const
  {
    out[0] = v[0];
    out[1] = v[1];
    out[2] = v[2];
    out[A] = v[A] - c * s;
  }
  void sub_inplace(double c, double *v) const { v[A] -= c * s; }
  void cross_n(const double *w, double *out) const
  {
    if (A == 2) {
      out[0] = w[1] * s;
      out[1] = -(w[0] * s);
      out[2] = 0.0;
    } else {
      out[0] = -(w[2] * s);
      out[1] = 0.0;
      out[2] = w[0] * s;
    }
  }
  void scale_add(double c, const double *v, double *out) const
  {
    out[0] = v[0];
    out[1] = v[1];
    out[2] = v[2];
    out[A] = c * s + v[A];
  }
  void minus_n_cross(const double *v, double *out) const
  {
    if (A == 2) {
      out[0] = s * v[1];
      out[1] = -(s * v[0]);
      out[2] = 0.0;
    } else {
      out[0] = -(s * v[2]);
      out[1] = 0.0;
      out[2] = s * v[0];
    }
  }
};

/* Paper's contact law, one contact. n = (x_i - x_j) / r (grain minus wall point for a
   wall), delta = r_i + r_j - r the overlap (r_i - r for a wall), vr = v_i - v_j, wr =
   r_i w_i + r_j w_j, damp the normal dashpot (damping()), hist the tangential spring of i
   (updated in place when update != 0). Writes the force on i to force[3] and the vector
   -(n x F_t) to tq[3] (torque per unit lever arm); returns the total normal force
   (spring + dashpot). */
struct Law {
  double kn, kt, dampn, xt, mu;    // dampn = 2 zeta_n = -2 ln e_n / sqrt(pi^2 + ln^2 e_n)
  double ktinv;                    // 1 / k_t

  void set(double kn_, double en, double kt_, double xt_, double mu_)
  {
    kn = kn_;
    kt = kt_;
    xt = xt_;
    mu = mu_;
    const double logcor = log(en);
    dampn = -2.0 * logcor / sqrt(M_PI * M_PI + logcor * logcor);
    ktinv = 1.0 / kt;
  }

  // 2 zeta_n sqrt(k_n m_eff): the normal dashpot of a pair (constant while it lasts)
  inline double damping(double meff) const { return dampn * sqrt(meff * kn); }

  template <class N>
  inline double contact(const N &nx, double delta, const double *vr, const double *wr,
                        double damp, double dt, int update, double *hist, double *force,
                        double *tq) const
  {
    const double vnnr = nx.dot(vr);
    double vt[3];
    nx.sub(vr, vnnr, vt);
    // relative tangential velocity at the contact: vt - wr x n
    double wxn[3];
    nx.cross_n(wr, wxn);
    const double vtr[3] = {vt[0] - wxn[0], vt[1] - wxn[1], vt[2] - wxn[2]};

    const double fne = kn * delta;
    const double fntot = fne - damp * vnnr;
    const double fscrit = mu * fabs(fntot);
    const double dampt = xt * damp;

    if (update) {
      // keep the spring in the tangent plane, preserving its length
      const double rsht = nx.dot(hist);
      if (fabs(rsht) * kt > EPSILON * fscrit) {
        const double shr2 = dot3(hist, hist);
        nx.sub_inplace(rsht, hist);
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
        hist[0] = -(fs[0] - fdamp[0]) * ktinv;
        hist[1] = -(fs[1] - fdamp[1]) * ktinv;
        hist[2] = -(fs[2] - fdamp[2]) * ktinv;
      } else {
        fs[0] = fs[1] = fs[2] = 0.0;
      }
    }
    nx.scale_add(fntot, fs, force);
    nx.minus_n_cross(fs, tq);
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
  // Per neighbour-list slot, for the pair style's force loop (O(1) access): slot
  // first[i] + jj of owned atom i is its jj-th neighbour in the pair's list; hist holds
  // the tangential spring of i for that pair (3 values), damp its normal dashpot, touch
  // whether it is in contact. Valid from the post_neighbor() after a list build until the
  // next build (a `run ... pre no` goes on with them).
  int *first = nullptr;            // first slot of each owned atom (indexed by atom)
  double *hist = nullptr;          // 3 per slot
  double *damp = nullptr;          // 1 per slot: the pair's normal dashpot (set in contact)
  char *touch = nullptr;           // 1 per slot: 0 apart, 1 in contact, 2 carried over a
                                   // list build (in contact, damp not set yet)
  int mapped = 0;                  // 1 once slots match the pair's current list
  int synced = 1;                  // 1: the per-atom lists hold what the slots hold (no
                                   // force pass since the last copy); they, not the slots,
                                   // are current when atoms were moved between runs
  int nlocal_neigh = 0, nall_neigh = 0;    // atom counts of the list the slots follow

  // Per atom, between list builds, for migration and restart files (and the format of
  // the restart files written before the slots existed): the contacts an atom holds,
  // partner ID and the tangential spring of this atom; both atoms of a pair keep a copy.
  int *npart = nullptr;
  tagint **ptag = nullptr;
  double **shear = nullptr;
  double maxdelta = 0.0;           // largest overlap of this rank's pairs in the last pass
  Pair *pair = nullptr;            // the pair style whose list the slots follow
  int newton = 0;                  // that list is newton on (ghost pairs once over all ranks)

  FixChutePairHistory(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
  {
    // scalar: largest grain/grain overlap among THIS RANK's pairs at the last force pass [D]
    // (not reduced over ranks, so reading it is not collective: chute's samplers reduce it)
    scalar_flag = 1;
    global_freq = 1;
    extscalar = 0;
    restart_peratom = 1;
    restart_global = 1;    // only for write_restart(): the springs into the per-atom lists
    force_reneighbor = 1;  // see init()
    next_reneighbor = -1;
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
    memory->destroy(first);
    memory->destroy(hist);
    memory->destroy(damp);
    memory->destroy(touch);
  }

  int setmask() override
  {
    return FixConst::PRE_EXCHANGE | FixConst::POST_NEIGHBOR | FixConst::POST_RUN |
        FixConst::MIN_PRE_EXCHANGE | FixConst::MIN_POST_NEIGHBOR;
  }

  double compute_scalar() override { return maxdelta; }

  // LAMMPS initialises the system at every `run ... pre yes` and at write_restart, which
  // then moves atoms into the box and between ranks and creates the ghosts anew: the
  // neighbour list of a following `run ... pre no` would pair atoms by stale indices
  // (with newton on, forces on ghosts would go to the wrong owners). A list build at the
  // next step makes it current (one extra build per checkpoint or `pre yes` run).
  void init() override { next_reneighbor = update->ntimestep + 1; }

  // The atoms' contacts -> the slots of the list just built: each pair takes the spring
  // its first atom holds for that partner (a linear scan of its few partners, once per
  // neighbour at a list build); pairs without one start at zero, out of contact.
  void post_neighbor() override
  {
    NeighList *list = pair ? pair->list : nullptr;
    if (!list) return;
    nlocal_neigh = atom->nlocal;
    nall_neigh = atom->nlocal + atom->nghost;
    const int inum = list->inum;
    int *ilist = list->ilist, *numneigh = list->numneigh, **firstneigh = list->firstneigh;
    if (nlocal_neigh > maxfirst) {
      maxfirst = atom->nmax;
      memory->destroy(first);
      memory->create(first, maxfirst, "chute/pair/history:first");
    }
    int n = 0;
    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      first[i] = n;
      n += numneigh[i];
    }
    if (n > maxslot) {
      maxslot = n + n / 4 + 64;
      memory->destroy(hist);
      memory->destroy(damp);
      memory->destroy(touch);
      memory->create(hist, 3 * (bigint) maxslot, "chute/pair/history:hist");
      memory->create(damp, maxslot, "chute/pair/history:damp");
      memory->create(touch, maxslot, "chute/pair/history:touch");
    }
    tagint *tag = atom->tag;
    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      const int jnum = numneigh[i];
      double *h = &hist[3 * (bigint) first[i]];
      char *t = &touch[first[i]];
      const int np = npart[i];
      if (np == 0) {
        memset(h, 0, 3 * sizeof(double) * jnum);
        memset(t, 0, jnum);
        continue;
      }
      const int *jlist = firstneigh[i];
      const tagint *pt = ptag[i];
      for (int jj = 0; jj < jnum; jj++) {
        const tagint tj = tag[jlist[jj] & NEIGHMASK];
        int k = 0;
        while (k < np && pt[k] != tj) k++;
        if (k < np) {
          t[jj] = 2;    // in contact, its damping coefficient to be set by the pair
          h[3 * jj] = shear[i][3 * k];
          h[3 * jj + 1] = shear[i][3 * k + 1];
          h[3 * jj + 2] = shear[i][3 * k + 2];
        } else {
          t[jj] = 0;
          h[3 * jj] = h[3 * jj + 1] = h[3 * jj + 2] = 0.0;
        }
      }
    }
    mapped = 1;
  }
  void setup_post_neighbor() override { post_neighbor(); }
  void min_post_neighbor() override { post_neighbor(); }

  // The slots -> the atoms' contacts, before atoms migrate (and at the end of every run,
  // for restart files and the next run's setup): the first atom of a pair keeps its
  // spring, the second the opposite one; with newton on, the copies of ghost atoms are
  // sent back to their owners (reverse communication). Nothing to do when no force pass
  // came since the last copy: then the per-atom lists are current and the slots may not
  // be (write_restart between runs moves atoms and rebuilds the ghosts, and the next run
  // starts with a list build whose pre_exchange must not read the old list).
  void pre_exchange() override
  {
    NeighList *list = pair ? pair->list : nullptr;
    if (synced || !mapped || !list) return;
    const int nclear = newton ? nall_neigh : nlocal_neigh;
    for (int i = 0; i < nclear; i++) npart[i] = 0;
    tagint *tag = atom->tag;
    const int inum = list->inum;
    int *ilist = list->ilist, *numneigh = list->numneigh, **firstneigh = list->firstneigh;
    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      const int jnum = numneigh[i];
      const double *h = &hist[3 * (bigint) first[i]];
      const char *t = &touch[first[i]];
      const int *jlist = firstneigh[i];
      for (int jj = 0; jj < jnum; jj++) {
        if (!t[jj]) continue;
        const int j = jlist[jj] & NEIGHMASK;
        const double *hh = &h[3 * jj];
        add(i, tag[j], hh[0], hh[1], hh[2]);
        if (newton || j < nlocal_neigh) add(j, tag[i], -hh[0], -hh[1], -hh[2]);
      }
    }
    if (newton) comm->reverse_comm_variable(this);
    const int nlocal = atom->nlocal;
    for (int i = nlocal_neigh; i < nlocal; i++) npart[i] = 0;
    synced = 1;
    // the slots stay valid: a following `run ... pre no` goes on with them
  }

  // restart files written during a run (`restart N`) get the springs of this step, as
  // those written by the write_restart command between runs (after post_run) do
  void write_restart(FILE *fp) override
  {
    pre_exchange();
    if (comm->me == 0) {
      int size = 0;
      fwrite(&size, sizeof(int), 1, fp);
    }
  }
  void min_pre_exchange() override { pre_exchange(); }
  void post_run() override { pre_exchange(); }

  // ghost copies -> owners (newton on): count, then (tag, spring) per contact
  int pack_reverse_comm_size(int n, int firstatom) override
  {
    int m = 0;
    for (int i = firstatom; i < firstatom + n; i++) m += 1 + 4 * npart[i];
    return m;
  }

  int pack_reverse_comm(int n, int firstatom, double *buf) override
  {
    int m = 0;
    for (int i = firstatom; i < firstatom + n; i++) {
      buf[m++] = npart[i];
      for (int k = 0; k < npart[i]; k++) {
        buf[m++] = (double) ptag[i][k];
        buf[m++] = shear[i][3 * k];
        buf[m++] = shear[i][3 * k + 1];
        buf[m++] = shear[i][3 * k + 2];
      }
    }
    return m;
  }

  void unpack_reverse_comm(int n, int *list, double *buf) override
  {
    int m = 0;
    for (int ii = 0; ii < n; ii++) {
      const int j = list[ii];
      const int c = (int) buf[m++];
      for (int k = 0; k < c; k++, m += 4)
        add(j, (tagint) buf[m], buf[m + 1], buf[m + 2], buf[m + 3]);
    }
  }

  void grow_arrays(int nmax) override
  {
    memory->grow(npart, nmax, "chute/pair/history:npart");
    memory->grow(ptag, nmax, MAXCONTACT, "chute/pair/history:ptag");
    memory->grow(shear, nmax, 3 * MAXCONTACT, "chute/pair/history:shear");
  }

  void copy_arrays(int i, int j, int /*delflag*/) override
  {
    npart[j] = npart[i];
    for (int k = 0; k < npart[i]; k++) ptag[j][k] = ptag[i][k];
    for (int k = 0; k < 3 * npart[i]; k++) shear[j][k] = shear[i][k];
  }

  void set_arrays(int i) override { npart[i] = 0; }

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
    for (int k = 0; k < n; k++) ptag[nlocal][k] = (tagint) buf[m++];
    for (int k = 0; k < 3 * n; k++) shear[nlocal][k] = buf[m++];
    return m;
  }

  // restart format unchanged from the per-atom storage (files of either version load)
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
    for (int k = 0; k < n; k++) ptag[nlocal][k] = (tagint) extra[nlocal][m++];
    for (int k = 0; k < 3 * n; k++) shear[nlocal][k] = extra[nlocal][m++];
    mapped = 0;
    synced = 1;
  }

  int size_restart(int i) override { return 2 + 4 * npart[i]; }
  int maxsize_restart() override { return 2 + 4 * MAXCONTACT; }

  // The spring atom i holds for its contact with j, or nullptr; sign = -1 when it was
  // found as j's (the opposite of i's). During a run (after a force pass) from the slots
  // of the pair's list, else (between runs) from the per-atom lists, by partner ID.
  const double *find(int i, int j, double &sign) const
  {
    sign = 1.0;
    NeighList *list = pair ? pair->list : nullptr;
    tagint *tag = atom->tag;
    if (!synced && mapped && list) {
      const int pairs[2][2] = {{i, j}, {j, i}};
      for (int s = 0; s < 2; s++) {
        const int a = pairs[s][0], b = pairs[s][1];
        if (a >= nlocal_neigh) continue;
        const int *jlist = list->firstneigh[a];
        for (int jj = 0; jj < list->numneigh[a]; jj++) {
          const int k = jlist[jj] & NEIGHMASK;
          if (k == b || tag[k] == tag[b]) {
            if (!touch[first[a] + jj]) return nullptr;
            sign = s ? -1.0 : 1.0;
            return &hist[3 * ((bigint) first[a] + jj)];
          }
        }
      }
      return nullptr;
    }
    const int nlocal = atom->nlocal;
    if (i < nlocal)
      for (int k = 0; k < npart[i]; k++)
        if (ptag[i][k] == tag[j]) return &shear[i][3 * k];
    if (j < nlocal)
      for (int k = 0; k < npart[j]; k++)
        if (ptag[j][k] == tag[i]) {
          sign = -1.0;
          return &shear[j][3 * k];
        }
    return nullptr;
  }

  double memory_usage() override
  {
    return (double) atom->nmax * (sizeof(int) + MAXCONTACT * (sizeof(tagint) + 3 * sizeof(double))) +
        (double) maxfirst * sizeof(int) + (double) maxslot * (4 * sizeof(double) + 1);
  }

 private:
  int maxfirst = 0, maxslot = 0;

  void add(int i, tagint partner, double h0, double h1, double h2)
  {
    const int n = npart[i];
    if (n == MAXCONTACT)
      error->one(FLERR, "chute/granular: atom {} touches more than {} grains at once "
                        "(overlapping start or exploding run; check dt and the initial state)",
                 atom->tag[i], MAXCONTACT);
    ptag[i][n] = partner;
    shear[i][3 * n] = h0;
    shear[i][3 * n + 1] = h1;
    shear[i][3 * n + 2] = h2;
    npart[i] = n + 1;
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
    // newton on (LAMMPS's default): a half list holding a pair with a ghost atom on one
    // rank only, forces on ghosts summed back by LAMMPS's reverse communication and
    // histories by the fix's; newton off: such pairs on both ranks, nothing sent back
    newton_list = force->newton_pair;
    neighbor->add_request(this, newton_list ? NeighConst::REQ_SIZE
                                            : NeighConst::REQ_SIZE | NeighConst::REQ_NEWTON_OFF);
    dt = update->dt;

    Fix *f = modify->get_fix_by_id("CHUTE_PAIR_HISTORY");
    if (!f) f = modify->add_fix("CHUTE_PAIR_HISTORY all chute/pair/history");
    history = dynamic_cast<FixChutePairHistory *>(f);
    if (!history) error->all(FLERR, "fix CHUTE_PAIR_HISTORY is not a chute/pair/history fix");
    history->pair = this;
    history->newton = newton_list;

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

    // LAMMPS's per-atom 3-vectors are contiguous: index them flat (fewer loads)
    typedef double dbl3[3];
    const dbl3 *const x = (const dbl3 *) atom->x[0];
    const dbl3 *const v = (const dbl3 *) atom->v[0];
    const dbl3 *const omega = (const dbl3 *) atom->omega[0];
    dbl3 *const f = (dbl3 *) atom->f[0];
    dbl3 *const torque = (dbl3 *) atom->torque[0];
    const double *const radius = atom->radius;
    const int nlocal = atom->nlocal;

    if (!history->mapped)
      error->one(FLERR, "pair chute/granular: contact histories not mapped to the neighbour list");
    history->synced = 0;    // the slots move on from here
    double maxdelta = 0.0;
    const int inum = list->inum;
    const int *const ilist = list->ilist;
    const int *const numneigh = list->numneigh;
    int **const firstneigh = list->firstneigh;

    const int newton = newton_list;
    const int *const firstslot = history->first;
    double *const allhist = history->hist;
    double *const alldamp = history->damp;
    char *const alltouch = history->touch;

    for (int ii = 0; ii < inum; ii++) {
      const int i = ilist[ii];
      const double xi = x[i][0], yi = x[i][1], zi = x[i][2];
      const double radi = radius[i];
      const int *const jlist = firstneigh[i];
      const int jnum = numneigh[i];
      double *const hall = allhist + 3 * (bigint) firstslot[i];
      double *const dall = alldamp + firstslot[i];
      char *const touch = alltouch + firstslot[i];
      double fxi = 0.0, fyi = 0.0, fzi = 0.0, txi = 0.0, tyi = 0.0, tzi = 0.0;
      for (int jj = 0; jj < jnum; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        const double dx[3] = {xi - x[j][0], yi - x[j][1], zi - x[j][2]};
        const double rsq = dot3(dx, dx);
        const double radj = radius[j];
        const double radsum = radi + radj;
        double *const hi = hall + 3 * jj;
        if (rsq >= radsum * radsum) {
          // out of contact: the spring is forgotten
          if (touch[jj]) {
            touch[jj] = 0;
            hi[0] = hi[1] = hi[2] = 0.0;
          }
          continue;
        }
        if (touch[jj] != 1) {    // a new contact, or one carried over a list build
          touch[jj] = 1;
          dall[jj] = pair_damping(i, j);
        }

        // 1/r as r / r^2: the division starts with the square root, not after it
        const double rsqinv = 1.0 / rsq;
        const double r = sqrt(rsq);
        const double rinv = r * rsqinv;
        const double vr[3] = {v[i][0] - v[j][0], v[i][1] - v[j][1], v[i][2] - v[j][2]};
        const double wr[3] = {radi * omega[i][0] + radj * omega[j][0],
                              radi * omega[i][1] + radj * omega[j][1],
                              radi * omega[i][2] + radj * omega[j][2]};
        double force[3], tq[3];
        const GeneralNormal nx{{dx[0] * rinv, dx[1] * rinv, dx[2] * rinv}};
        law.contact(nx, radsum - r, vr, wr, dall[jj], dt, update_hist, hi, force, tq);
        const double half_delta = 0.5 * (radsum - r);
        if (radsum - r > maxdelta) maxdelta = radsum - r;

        fxi += force[0];
        fyi += force[1];
        fzi += force[2];
        const double li = radi - half_delta;
        txi += li * tq[0];
        tyi += li * tq[1];
        tzi += li * tq[2];

        if (newton || j < nlocal) {
          f[j][0] -= force[0];
          f[j][1] -= force[1];
          f[j][2] -= force[2];
          const double lj = radj - half_delta;
          torque[j][0] += lj * tq[0];
          torque[j][1] += lj * tq[1];
          torque[j][2] += lj * tq[2];
        }
        if (evflag)
          ev_tally_xyz(i, j, nlocal, newton, 0.0, 0.0, force[0], force[1], force[2], dx[0], dx[1],
                       dx[2]);
      }
      f[i][0] += fxi;
      f[i][1] += fyi;
      f[i][2] += fzi;
      torque[i][0] += txi;
      torque[i][1] += tyi;
      torque[i][2] += tzi;
    }
    history->maxdelta = maxdelta;
  }

  // the normal dashpot coefficient of pair (i, j): m_eff = m_i m_j / (m_i + m_j), or the
  // mass of the moving grain when the other is held by fix freeze (a glued base grain)
  double pair_damping(int i, int j) const
  {
    const double mi = atom->rmass[i], mj = atom->rmass[j];
    double meff = mi * mj / (mi + mj);
    if (atom->mask[i] & freeze_group_bit) meff = mj;
    if (atom->mask[j] & freeze_group_bit) meff = mi;
    return law.damping(meff);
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
    double h[3] = {0.0, 0.0, 0.0};
    double sign = 1.0;
    if (const double *hs = history->find(i, j, sign))
      for (int k = 0; k < 3; k++) h[k] = sign * hs[k];
    double force[3], tq[3];
    const double rinv = r * (1.0 / rsq);    // as compute() has it
    const GeneralNormal nx{{dx[0] * rinv, dx[1] * rinv, dx[2] * rinv}};
    const double fn = law.contact(nx, radsum - r, vr, wr, pair_damping(i, j), dt, 0, h, force, tq);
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
    law.ktinv = 1.0 / law.kt;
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
  int newton_list = 0;    // 1: newton-on half list (pairs with a ghost once over all ranks)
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
        wall_contact<2>(i, dz, rad, x, v, omega, f, torque, rmass, update_hist, &hist[i][0],
                        store ? &out[i][0] : nullptr);
      } else if (hist[i][0] != 0.0 || hist[i][1] != 0.0 || hist[i][2] != 0.0) {
        hist[i][0] = hist[i][1] = hist[i][2] = 0.0;
      }
      if (side) {
        const double d1 = x[i][1] - ylo, d2 = yhi - x[i][1];
        const double dy = d1 < d2 ? d1 : -d2;
        if (fabs(dy) < rad) {
          wall_contact<1>(i, dy, rad, x, v, omega, f, torque, rmass, update_hist, &hist[i][3],
                          store ? &out[i][8] : nullptr);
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

  // contact of grain i with the wall normal to axis A at signed distance d (grain centre
  // minus wall point, |d| < rad)
  template <int A>
  inline void wall_contact(int i, double d, double rad, double **x, double **v, double **omega,
                           double **f, double **torque, double *rmass, int update_hist,
                           double *h, double *out) const
  {
    const double r = fabs(d);
    const AxisNormal<A> nx{d * (1.0 / r)};
    const double wr[3] = {rad * omega[i][0], rad * omega[i][1], rad * omega[i][2]};
    double force[3], tq[3];
    law.contact(nx, rad - r, v[i], wr, law.damping(rmass[i]), dt, update_hist, h, force, tq);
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
      out[4] = x[i][0];
      out[5] = x[i][1];
      out[6] = x[i][2];
      out[4 + A] -= d;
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
