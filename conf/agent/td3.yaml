# TD3's actor (the default): it maximises the first critic's value of its action.
kind: td3
