"""``commrl-v1``: the first version of the paper's cooperative Q-learning, kept so that results naming
``commrl-v1`` can be reproduced. It is ``commrl-v2`` (commrl.py, where every choice is documented) without
what v2 added:

* no **intent**: a teammate's received Q-values are merged, but say nothing of the cell it enters next;
* no **unseen goals**: with nothing unexplored reachable, a robot does not go to see the cells teammates
  explored whose walls it was not sent (with ``share_walls`` false);
* no **policy weights** (own_bonus, mate_land, gain, intent, a trained ``policy`` file): its parameters are
  v2's others, with the same defaults.
"""

from __future__ import annotations

from swarm.robot.strategies import commrl

#: v2's parameters less the ones v2 added.
PARAMS = {name: p for name, p in commrl.PARAMS.items()
          if name not in ("intent", "own_bonus", "mate_land", "gain", "policy")}


class CommRL(commrl.CommRL):
    """commrl-v2 with the intent, the unseen goals and the policy weights switched off."""

    id = "commrl-v1"
    PARAMS = PARAMS
    POLICY_WEIGHTS = ()
    _INTENT = False
    _SEE_UNSEEN = False
