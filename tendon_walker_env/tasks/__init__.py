"""What a walk is asked and how it is judged, in one home: the command the task gives
(:mod:`.command`), the observation's layout (:mod:`.observation`), when an episode ends
(:mod:`.termination`), the reward (its terms in :mod:`.reward_terms`, their sum and state in
:mod:`.reward`), every perturbation (the registry in :mod:`.perturbations`, the built-in
families in :mod:`.families`) and the per-episode metrics (:mod:`.metrics`).

Importing the package registers the built-in reward terms and perturbation families.
"""

from tendon_walker_env.tasks import families, reward_terms

__all__ = ["families", "reward_terms"]
