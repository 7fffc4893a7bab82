"""Gymnasium environments on the arm (optional: ``pip install "armlaws[gym]"``).

Importing this package registers the environments of ``armlaws.gym.registration.ENVS`` with
Gymnasium (``gymnasium.make("armlaws/ED7220C-Reach-v0")``); ``gymnasium`` is imported by this
package only.
"""

from armlaws.gym.registration import register_all

register_all()
