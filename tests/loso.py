"""One walk of the default database rebuilt from the other subjects at its own hypotheses, on its own
skeleton, as ``validate --loso`` rebuilds it (shared by the retargeting and fore-aft tests)."""

from __future__ import annotations

import numpy as np

from gaitexport.method.retarget import retarget
from gaitexport.model.speed import fit_profile
from gaitexport.studies.validate import own_hypotheses, own_skeleton


def rebuilt_without_its_subject(database, walk_id: str, **options):
    """(the walk, its rebuild): from ``database``'s pool less the walk's subject and that pool's average speed
    profile; ``options`` go to :func:`~gaitexport.method.retarget.retarget`."""
    pool = database.pool
    walk = pool[database.walks.position(walk_id)]
    left = pool.rows(np.array([w.subject != walk.subject for w in pool]))
    profile = fit_profile(left.profile_samples(), database.speed_profile.basis)
    return walk, retarget(database, own_skeleton(walk), own_hypotheses(walk), walks=left, speed_profile=profile,
                          **options)
