from sb3_marl.facmac.facmac import FACMAC
from sb3_marl.facmac.policies import FACMACPolicy, MlpPolicy, MixingNetwork

__all__ = ["FACMAC", "FACMACPolicy", "MixingNetwork", "MlpPolicy"]
