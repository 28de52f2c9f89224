// The task registry: PBAC_TASK(id, factory, variant, model), one line per task id.
// The factory is defined in vecenv/tasks/<name>.cc as
//   std::shared_ptr<const Task> factory(const TaskRequest& request);
// and receives the line's id, variant and model: the file of vecenv/models/ that LoadTaskModel
// compiles ("" for a task without a MuJoCo model). Order here is the order of `pbac envs`.
PBAC_TASK("hopper", MakeHopper, "dense", "hopper.xml")
PBAC_TASK("hopper-sparse", MakeHopper, "sparse", "hopper.xml")
PBAC_TASK("hopper-verysparse", MakeHopper, "verysparse", "hopper.xml")
PBAC_TASK("walker2d", MakeWalker2d, "dense", "walker2d.xml")
PBAC_TASK("walker2d-sparse", MakeWalker2d, "sparse", "walker2d.xml")
PBAC_TASK("halfcheetah", MakeHalfCheetah, "dense", "halfcheetah.xml")
PBAC_TASK("halfcheetah-sparse", MakeHalfCheetah, "sparse", "halfcheetah.xml")
PBAC_TASK("ant", MakeAnt, "dense", "ant.xml")
PBAC_TASK("ant-sparse", MakeAnt, "sparse", "ant.xml")
PBAC_TASK("ant-verysparse", MakeAnt, "verysparse", "ant.xml")
PBAC_TASK("humanoid", MakeHumanoid, "dense", "humanoid.xml")
PBAC_TASK("humanoid-sparse", MakeHumanoid, "sparse", "humanoid.xml")
PBAC_TASK("humanoid-verysparse", MakeHumanoid, "verysparse", "humanoid.xml")
PBAC_TASK("cartpole-swingup", MakeCartpole, "swingup", "cartpole.xml")
PBAC_TASK("cartpole-swingup_sparse", MakeCartpole, "swingup_sparse", "cartpole.xml")
PBAC_TASK("reacher-easy", MakeReacher, "easy", "reacher.xml")
PBAC_TASK("reacher-hard", MakeReacher, "hard", "reacher.xml")
PBAC_TASK("ball_in_cup-catch", MakeBallInCup, "catch", "ball_in_cup.xml")
PBAC_TASK("pendulum", MakePendulum, "gymnasium", "")
PBAC_TASK("metaworld-reach", MakeMetaWorldReach, "goal-hidden-sparse", "metaworld_sawyer_reach.xml")
PBAC_TASK("metaworld-drawer-close", MakeMetaWorldDrawer, "close", "metaworld_sawyer_drawer.xml")
PBAC_TASK("metaworld-drawer-open", MakeMetaWorldDrawer, "open", "metaworld_sawyer_drawer.xml")
PBAC_TASK("metaworld-window-open", MakeMetaWorldWindow, "open", "metaworld_sawyer_window.xml")
PBAC_TASK("metaworld-window-close", MakeMetaWorldWindow, "close", "metaworld_sawyer_window.xml")
