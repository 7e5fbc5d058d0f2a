/* facecast.h is plain C99: this file is compiled with -std=c99 -pedantic -Wall -Wextra -Werror
   (tests/capi/CMakeLists.txt) and touches every type and function the header declares. */
#include "facecast/facecast.h"

#include <stdio.h>

static void on_event(void* user, const facecast_event* event) {
  (void)user;
  (void)event;
}

static void on_frame(void* user, const facecast_frame* frame, facecast_sample_state state) {
  (void)user;
  (void)frame;
  (void)state;
}

int main(void) {
  facecast_client* client = NULL;
  facecast_options options;
  facecast_frame frame;
  facecast_event event;
  facecast_member members[8];
  facecast_stats stats;
  facecast_member_stats member_stats;
  facecast_sample_state state;
  size_t count = 0;
  int major, minor, patch, id, version, channels;
  unsigned char token[448] = {0};
  facecast_version(&major, &minor, &patch);
  facecast_schema(&id, &version, &channels);
  printf("libfacecast %d.%d.%d, schema %d v%d, %d channels, %s first, %s\n", major, minor, patch,
         id, version, channels, facecast_channel_name(0), facecast_status_name(FACECAST_OK));
  (void)facecast_drop_reason_name(0);
  (void)facecast_now_us();
  facecast_options_init(&options);
  facecast_frame_init(&frame);
  if (facecast_connect_bytes(token, sizeof token, &options, &client) != FACECAST_OK &&
      facecast_connect_file("/nonexistent.token", NULL, &client) != FACECAST_OK) {
    printf("expected: %s\n", facecast_last_error());
    return 0;
  }
  facecast_set_token_file(client, "x");
  facecast_set_token_bytes(client, token, sizeof token);
  facecast_publish(client, &frame);
  facecast_poll_event(client, &event);
  facecast_roster(client, members, 8, &count);
  facecast_sample(client, 1, facecast_now_us(), &frame, &state);
  facecast_set_event_callback(client, on_event, NULL);
  facecast_set_frame_callback(client, on_frame, NULL);
  facecast_dispatch(client, &count);
  facecast_get_stats(client, &stats);
  facecast_get_member_stats(client, 1, &member_stats);
  facecast_disconnect(client);
  return 1;
}
