# TD3-FORK (Wei & Ying 2021): a system network and a reward network learnt from the replay
# batches let the actor look agent.fork.horizon model steps ahead; its keys: agent.fork.*
kind: fork
