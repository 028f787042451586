# Lockstep simulation handshake: a participant says it has finished a simulation step.
# Used only in simulation; a real vehicle never publishes it.
# header.stamp: the sim time of the finished step. header.frame_id: unused (empty).
#
# The sim clock advances to the next step only when every participant it waits for has
# acknowledged the current one. Each ack also tells how many messages the participant has
# published so far on each of its output topics, so that a consumer can wait until it has
# received all of them before doing its own step (DDS gives no ordering across topics).

int64 STEP_READY = -1            # `step` value meaning "started, subscriptions matched"
std_msgs/Header header
string participant               # node name of the participant
int64 step                       # index of the finished step, or STEP_READY
string[] topics                  # fully qualified output topics of the participant
uint64[] published_counts        # messages published on topics[i] since start [-]

# Start-up handshake (filled in STEP_READY acks only): DDS matches a reader and a writer on
# each side separately, so "my reader sees your writer" does not mean "your writer sees my
# reader". The clock starts only when every participant's writers have matched as many
# subscriptions as there are participants that need their topics.
string[] input_topics            # topics this participant needs from other participants
uint32[] subscriber_counts       # matched subscriptions of each of `topics` [-]
