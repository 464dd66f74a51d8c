/*
 * The frame dispatcher: every frame the parser accepts (PROTOCOL.md, "Host -> device") is
 * checked for its type and length and handled here, and gets exactly one reply carrying its
 * tag; a frame that fails to parse gets an ERROR with tag 0.
 */
#ifndef POISE_COMMANDS_H
#define POISE_COMMANDS_H

#include <stdint.h>

/* Tag of the frame being answered: every reply echoes it (0 for a frame that failed to parse). */
extern uint8_t reply_tag;

/* The parser at its start. */
void commands_init(void);
/* Parse the bytes received so far; handle and answer each frame they complete. */
void commands_poll(void);

/* Replies (tag reply_tag). */
void send_error(uint8_t code, uint8_t detail);
void send_state(void);

#endif
