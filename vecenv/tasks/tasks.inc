// The task registry: PBAC_TASK(id, factory, variant), one line per task id.
// The factory is defined in vecenv/tasks/<name>.cc as
//   std::shared_ptr<const Task> factory(const TaskRequest& request);
// and receives the line's id and variant. Order here is the order of `pbac envs`.
PBAC_TASK("hopper", MakeHopper, "dense")
PBAC_TASK("hopper-sparse", MakeHopper, "sparse")
PBAC_TASK("hopper-verysparse", MakeHopper, "verysparse")
PBAC_TASK("walker2d", MakeWalker2d, "dense")
PBAC_TASK("walker2d-sparse", MakeWalker2d, "sparse")
PBAC_TASK("halfcheetah", MakeHalfCheetah, "dense")
PBAC_TASK("halfcheetah-sparse", MakeHalfCheetah, "sparse")
PBAC_TASK("ant", MakeAnt, "dense")
PBAC_TASK("ant-sparse", MakeAnt, "sparse")
PBAC_TASK("ant-verysparse", MakeAnt, "verysparse")
PBAC_TASK("humanoid", MakeHumanoid, "dense")
PBAC_TASK("humanoid-sparse", MakeHumanoid, "sparse")
PBAC_TASK("humanoid-verysparse", MakeHumanoid, "verysparse")
PBAC_TASK("cartpole-swingup", MakeCartpole, "swingup")
PBAC_TASK("cartpole-swingup_sparse", MakeCartpole, "swingup_sparse")
PBAC_TASK("reacher-easy", MakeReacher, "easy")
PBAC_TASK("reacher-hard", MakeReacher, "hard")
PBAC_TASK("ball_in_cup-catch", MakeBallInCup, "catch")
PBAC_TASK("pendulum", MakePendulum, "gymnasium")
PBAC_TASK("metaworld-reach", MakeMetaWorldReach, "goal-hidden-sparse")
